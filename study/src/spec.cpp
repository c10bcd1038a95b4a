#include "siloflow/study/spec.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <toml++/toml.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>

#include "siloflow/collector/collector.hpp"
#include "siloflow/collector/config.hpp"
#include "siloflow/common/key_table.hpp"
#include "siloflow/sim/spec.hpp"
#include "siloflow/study/analyze_config.hpp"
#include "siloflow_study_presets.hpp"  // generated from studies/*.toml: kPresets {name, text}
#include "siloflow/common/text_file.hpp"

namespace siloflow::study {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& m) { throw std::invalid_argument(m); }

using common::config_key;
using S = StudySpec;
const std::vector<common::ConfigKey<S>>& key_table() {
  // one key per line: a table
  // clang-format off
  static const std::vector<common::ConfigKey<S>> k{
      config_key<S>("study.name", "-", "run ids are NAME-R<R/d>", [](S& s) -> auto& { return s.name; }),
      config_key<S>("study.sim_preset", "-", "sim preset every run starts from (siloflow sim --list-presets)", [](S& s) -> auto& { return s.sim_preset; }),
      config_key<S>("study.sim_config", "-", "sim TOML file to start from instead of the preset", [](S& s) -> auto& { return s.sim_config; }),
      config_key<S>("study.radii_d", "d", "aperture radii, one run each", [](S& s) -> auto& { return s.radii_d; }),
      config_key<S>("study.discharge_time", "s", "each run's simulated time limit after the aperture opens", [](S& s) -> auto& { return s.discharge_time; }),
      config_key<S>("study.parallel", "-", "sims at once; 0 = cores / threads_per_sim", [](S& s) -> auto& { return s.parallel; }),
      config_key<S>("study.threads_per_sim", "-", "OpenMP threads of each sim; 0 = all cores (one sim at a time)", [](S& s) -> auto& { return s.threads_per_sim; }),
      config_key<S>("study.stop_converged", "-", "stop a run once its estimates reach the precision asked for ([analyze] v0_rel_err, W_rel_err)", [](S& s) -> auto& { return s.stop_converged; }),
      config_key<S>("study.shared_fill", "-", "fill and settle one packing (OUT/packing.h5, aperture closed) and start every run from it; false: each run fills and settles its own", [](S& s) -> auto& { return s.shared_fill; }),
      config_key<S>("study.checkpoint_snapshots", "-", "a sim checkpoint every this many snapshots, to resume from; 0 = only at a run's end", [](S& s) -> auto& { return s.checkpoint_snapshots; }),
      config_key<S>("study.status_seconds", "s", "wall seconds between redraws of the progress view", [](S& s) -> auto& { return s.status_seconds; }),
      config_key<S>("study.sim_set", "-", "extra sim keys for every run, [\"key=value\", ...] (or a [sim] table)", [](S& s) -> auto& { return s.sim_set; }),
      config_key<S>("study.collect_set", "-", "extra collector keys (or [collect] / [binning] tables)", [](S& s) -> auto& { return s.collect_set; }),
      config_key<S>("study.analyze_set", "-", "extra analyzer keys (or [analyze] / [binning] tables)", [](S& s) -> auto& { return s.analyze_set; }),
      config_key<S>("study.engine", "-", "who runs each radius: siloflow (its own sim), liggghts or lammps (an external code, [external] keys; docs/external-engines.md)", [](S& s) -> auto& { return s.engine; }),
      config_key<S>("external.input", "-", "the engine's input file (relative to the study file); it is given -var R, R_d, H, d, dump, plate, tdis, run_id, here", [](S& s) -> auto& { return s.external.input; }),
      config_key<S>("external.command", "-", "the engine's executable and options, [\"lmp\", \"-sf\", \"omp\"]; empty: liggghts or lmp", [](S& s) -> auto& { return s.external.command; }),
      config_key<S>("external.mpi_ranks", "-", "MPI ranks per run; > 1 runs the engine under external.mpirun -np N", [](S& s) -> auto& { return s.external.mpi_ranks; }),
      config_key<S>("external.mpirun", "-", "the MPI launcher", [](S& s) -> auto& { return s.external.mpirun; }),
      config_key<S>("external.vars", "-", "more variables for the input, [\"N=5000\", ...] (-var N 5000)", [](S& s) -> auto& { return s.external.vars; }),
      config_key<S>("external.dump", "-", "the dump the input writes to ${dump}, in the run's directory (a pattern 'dump.*.txt' for per-frame files)", [](S& s) -> auto& { return s.external.dump; }),
      config_key<S>("external.dim", "-", "3, or 2 (quasi-2D: the dump's y is ignored)", [](S& s) -> auto& { return s.external.dim; }),
      config_key<S>("external.d", "m", "grain diameter", [](S& s) -> auto& { return s.external.d; }),
      config_key<S>("external.silo_radius_d", "d", "H: the silo's radius (3D) or half-width (2D)", [](S& s) -> auto& { return s.external.silo_radius_d; }),
      config_key<S>("external.density", "kg/m^3", "grain density (a dump's mass column takes precedence)", [](S& s) -> auto& { return s.external.density; }),
      config_key<S>("external.gravity", "m/s^2", "g", [](S& s) -> auto& { return s.external.gravity; }),
      config_key<S>("external.dt", "s", "the engine's time step (the dump's timesteps times dt are times)", [](S& s) -> auto& { return s.external.dt; }),
      config_key<S>("external.center", "m", "the aperture's centre [x, y, z] in the dump's coordinates", [](S& s) -> auto& { return s.external.center; }),
      config_key<S>("external.open_step", "-", "the timestep at which the input opens the aperture", [](S& s) -> auto& { return s.external.open_step; }),
      config_key<S>("external.stop_file", "-", "on a stop, create this file in the run's directory (given as -var stopfile; LAMMPS: fix halt with is_file) and signal the engine only if it has not ended within external.stop_grace; empty: SIGINT at once", [](S& s) -> auto& { return s.external.stop_file; }),
      config_key<S>("external.stop_grace", "s", "seconds the engine has to end after a stop (SIGINT to its process group) before SIGTERM", [](S& s) -> auto& { return s.external.stop_grace; }),
  };
  // clang-format on
  return k;
}

// Keys each stage gets from the study itself, and what to set instead.
const std::map<std::string, std::string>& reserved_keys() {
  static const std::map<std::string, std::string> k{
      {"geometry.aperture_radius_d", "study.radii_d"},
      {"run.discharge_time", "study.discharge_time"},
      {"run.threads", "study.threads_per_sim"},
      {"io.checkpoint_every", "study.checkpoint_snapshots"},
      {"io.checkpoint_file", "nothing (checkpoints are OUT/checkpoints/RUN.h5)"},
      {"io.restart_file", "nothing (a study resumes from its checkpoints when run again on its directory)"},
      {"stream.endpoint", "nothing (the study connects its stages)"},
      {"stream.run_id", "study.name (run ids are NAME-R<R/d>)"},
      {"analyze.fields", "nothing (the study connects its stages)"},
      {"analyze.requests", "nothing (the study connects its stages)"},
      {"analyze.out", "--out"},
      {"analyze.exit_after_runs", "nothing (the study sets it)"},
      {"analyze.stop_converged", "study.stop_converged"},
      {"analyze.exit_when_idle", "nothing (the study ends the analyzer when every run has ended)"},
      {"stream.enabled", "nothing (a study's runs always stream to its collector)"},
      {"io.state_file", "nothing in a study (every run would write the same file); run `siloflow sim` for that"},
      {"io.vtk_dir", "nothing in a study (every run would write the same files); run `siloflow sim` for that"},
      {"collect.listen", "nothing (the study connects its stages)"},
      {"collect.fields", "nothing (the study connects its stages)"},
      {"collect.requests", "nothing (the study connects its stages)"},
      {"collect.recording", "nothing (the recording is OUT/recording.h5)"},
  };
  return k;
}

void check_not_reserved(const std::string& where, const std::string& assignment) {
  const std::string key = assignment.substr(0, assignment.find('='));
  if (assignment.find('=') == std::string::npos) fail(fmt::format("{}: \"{}\": expected key=value", where, assignment));
  const auto it = reserved_keys().find(key);
  if (it != reserved_keys().end())
    fail(fmt::format("{}: {} is set by the study for each run; set {} instead", where, key, it->second));
}

// key=value lines of a TOML table, nested tables joined with dots.
void flatten(const toml::table& t, const std::string& prefix, std::vector<std::string>& out) {
  for (const auto& [k, v] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const auto* sub = v.as_table()) {
      flatten(*sub, key, out);
      continue;
    }
    std::ostringstream o;
    o << toml::toml_formatter(v, toml::format_flags::none);
    out.push_back(key + "=" + o.str());
  }
}

sim::SimSpec sim_spec_of(const StudySpec& s, const StudyRun& run) {
  sim::SimSpec spec;
  if (!s.sim_config.empty())
    sim::apply_toml(spec, common::read_text_file(s.sim_config, "study.sim_config"), s.sim_config);
  else
    spec = sim::spec_from_preset(s.sim_preset);
  for (const auto& kv : s.sim_set) sim::apply_override(spec, kv);
  spec.geometry.aperture_radius_d = run.R_d;
  spec.run.discharge_time = s.discharge_time;
  spec.run.threads = s.threads_per_sim;
  return spec;
}

std::string num(double v) { return fmt::format("{:.17g}", v); }

// `sim` on the study's preset or sim file, then the study's keys and `keys` as --set.
std::vector<std::string> sim_command(const StudySpec& s, const std::vector<std::string>& keys) {
  std::vector<std::string> a{"sim"};
  if (!s.sim_config.empty())
    a.insert(a.end(), {"--config", s.sim_config});
  else
    a.insert(a.end(), {"--preset", s.sim_preset});
  for (const auto& x : keys) a.insert(a.end(), {"--set", x});
  return a;
}

}  // namespace

const std::vector<common::ConfigKey<StudySpec>>& study_keys() { return key_table(); }

std::vector<StudyRun> study_runs(const StudySpec& s) {
  std::vector<StudyRun> runs;
  for (double r : s.radii_d) runs.push_back({r, fmt::format("{}-R{:g}", s.name, r)});
  return runs;
}

std::vector<std::string> study_preset_names() {
  std::vector<std::string> n;
  for (const auto& p : kPresets) n.emplace_back(p.name);
  return n;
}

std::string study_preset_summary(std::string_view name) {
  // the preset's first comment sentence: "# NAME: what it is. ..."
  const std::string t = study_preset_text(name);
  std::string what;
  for (std::size_t p = 0; p < t.size() && t.compare(p, 1, "#") == 0;) {
    const auto e = t.find('\n', p);
    what += (what.empty() ? "" : " ") + t.substr(p + 2, e - p - 2);
    p = e == std::string::npos ? t.size() : e + 1;
  }
  what = what.substr(what.find(": ") == std::string::npos ? 0 : what.find(": ") + 2);
  std::size_t end = what.find(". ");
  while (end != std::string::npos && end > 0 && what[end - 1] == '.') end = what.find(". ", end + 1);
  return what.substr(0, end == std::string::npos ? end : end + 1);
}

std::string study_preset_text(std::string_view name) {
  for (const auto& p : kPresets)
    if (p.name == name) return std::string(p.text);
  fail(fmt::format("--preset {}: unknown study preset (known: {})", name, fmt::join(study_preset_names(), ", ")));
}

void apply_study_toml(StudySpec& s, std::string_view text, std::string_view origin) {
  toml::table t;
  try {
    t = toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    fail(fmt::format("{}:{}: {}", origin, e.source().begin.line, e.description()));
  }
  // [study] first: its sim_set / analyze_set / collect_set arrays are set there, and the
  // tables below add to them (the document's tables come in name order, [sim] before [study])
  if (const auto* st = t["study"].as_table()) {
    for (const auto& [k, v] : *st) {
      try {
        common::apply_key(study_keys(), s, "study." + std::string(k.str()), v, "siloflow study --list-keys");
      } catch (const std::invalid_argument& e) { fail(fmt::format("{}: {}", origin, e.what())); }
    }
  }
  for (const auto& [section, node] : t) {
    const std::string name(section.str());
    const auto* tab = node.as_table();
    if (!tab)
      fail(fmt::format("{}: {}: expected a [section] ([study], [sim...], [analyze], [binning], [collect])", origin,
                       name));
    if (name == "study") {
      continue;  // above
    } else if (name == "external") {
      for (const auto& [k, v] : *tab) {
        try {
          common::apply_key(study_keys(), s, "external." + std::string(k.str()), v, "siloflow study --list-keys");
        } catch (const std::invalid_argument& e) { fail(fmt::format("{}: {}", origin, e.what())); }
      }
      // the input is named relative to the study file
      const fs::path file(origin);
      if (!s.external.input.empty() && fs::path(s.external.input).is_relative() && fs::is_regular_file(file))
        s.external.input = (fs::absolute(file).parent_path() / s.external.input).lexically_normal().string();
    } else if (name == "sim") {
      flatten(*tab, "", s.sim_set);
    } else if (name == "analyze" || name == "collect") {
      flatten(*tab, name, name == "analyze" ? s.analyze_set : s.collect_set);
    } else if (name == "binning") {
      std::vector<std::string> kv;
      flatten(*tab, "binning", kv);
      s.collect_set.insert(s.collect_set.end(), kv.begin(), kv.end());
      s.analyze_set.insert(s.analyze_set.end(), kv.begin(), kv.end());
    } else {
      fail(fmt::format("{}: [{}]: unknown section (known: [study], [sim], [analyze], [binning], [collect], [external])",
                       origin, name));
    }
  }
}

void apply_study_override(StudySpec& s, std::string_view a) {
  common::apply_override(study_keys(), s, a, "siloflow study --list-keys");
}

void validate(const StudySpec& s) {
  if (s.name.empty() || s.name.find_first_of(" /\\\"'") != std::string::npos)
    fail(fmt::format("study.name = \"{}\": give a non-empty name without spaces, slashes or quotes", s.name));
  if (s.radii_d.empty()) fail("study.radii_d = []: must list at least one radius");
  if (s.name.size() > 200) fail(fmt::format("study.name: {} characters; at most 200 (it names files)", s.name.size()));
  for (double r : s.radii_d)
    if (!(r > 0)) fail(fmt::format("study.radii_d: {} must be > 0", r));
  auto runs = study_runs(s);
  for (std::size_t i = 0; i < runs.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (runs[i].id == runs[j].id)
        fail(fmt::format("study.radii_d: {} and {} give the same run id {}", runs[j].R_d, runs[i].R_d, runs[i].id));
  if (!(s.discharge_time > 0)) fail(fmt::format("study.discharge_time = {}: must be > 0", s.discharge_time));
  if (s.parallel < 0) fail(fmt::format("study.parallel = {}: must be >= 0", s.parallel));
  if (s.threads_per_sim < 0)
    fail(fmt::format("study.threads_per_sim = {}: must be >= 0 (0 = all cores)", s.threads_per_sim));
  if (s.checkpoint_snapshots < 0)
    fail(fmt::format("study.checkpoint_snapshots = {}: must be >= 0", s.checkpoint_snapshots));
  if (!(s.status_seconds > 0 && s.status_seconds < 1e6))
    fail(fmt::format("study.status_seconds = {}: must be > 0", s.status_seconds));
  for (const auto& kv : s.sim_set) check_not_reserved("study.sim_set", kv);
  if (s.shared_fill)
    for (const auto& kv : s.sim_set)
      if (kv.rfind("io.init_file=", 0) == 0)
        fail(
            "study.shared_fill = true and [sim.io] init_file are exclusive: the shared fill writes the packing every "
            "run starts from; set study.shared_fill = false to start from your own");
  for (const auto& kv : s.analyze_set) check_not_reserved("study.analyze_set", kv);
  for (const auto& kv : s.collect_set) check_not_reserved("study.collect_set", kv);
  validate_external(s);
  // each stage's own checks, here, before anything starts (an external engine's input is its own to check)
  if (!is_external(s))
    for (const auto& run : runs) {
      try {
        sim::validate(sim_spec_of(s, run));
      } catch (const std::invalid_argument& e) {
        fail(fmt::format("run {} (study.radii_d {}): {}", run.id, run.R_d, e.what()));
      }
    }
  AnalyzeConfig a;
  for (const auto& kv : s.analyze_set) apply_override(a, kv);
  validate(a);
  collector::CollectorSpec c;
  for (const auto& kv : s.collect_set) collector::apply_override(c, kv);
  collector::validate(c);
}

std::string to_toml(const StudySpec& s) {
  std::string o = "# the resolved study (siloflow study); a resumed study reads it back\n";
  std::string section;
  for (const auto& k : study_keys()) {
    const auto dot = k.name.find('.');
    if (k.name.substr(0, dot) != section) {
      section = k.name.substr(0, dot);
      if (section == "external" && !is_external(s)) break;  // the last section: only for an external engine
      o += (o.back() == '\n' && section != "study" ? "\n[" : "[") + section + "]\n";
    }
    o += k.name.substr(dot + 1) + " = " + k.show(s) + "\n";
  }
  return o;
}

std::vector<std::string> changed_keys(const StudySpec& a, const StudySpec& b) {
  std::vector<std::string> out;
  for (const auto& k : study_keys())
    if (k.show(a) != k.show(b)) out.push_back(fmt::format("{} ({} -> {})", k.name, k.show(a), k.show(b)));
  return out;
}

std::vector<std::string> sim_arguments(const StudySpec& s, const StudyRun& run, const SimLaunch& l) {
  const sim::SimSpec spec = sim_spec_of(s, run);
  std::vector<std::string> kv = s.sim_set;
  kv.insert(kv.end(), {"geometry.aperture_radius_d=" + num(run.R_d), "run.discharge_time=" + num(s.discharge_time),
                       "run.threads=" + std::to_string(s.threads_per_sim), "stream.endpoint=" + l.endpoint,
                       "stream.run_id=" + run.id, "stream.connect_timeout=30", "io.checkpoint_file=" + l.checkpoint,
                       "io.checkpoint_every=" + std::to_string(s.checkpoint_snapshots * sim::snapshot_steps(spec))});
  if (!l.progress.empty()) kv.push_back("io.progress_file=" + l.progress);
  if (l.restart)
    kv.push_back("io.restart_file=" + l.checkpoint);
  else if (!l.init_file.empty())
    kv.push_back("io.init_file=" + l.init_file);
  return sim_command(s, kv);
}

std::vector<std::string> fill_arguments(const StudySpec& s, const std::string& state_file, int threads,
                                        const std::string& progress_file) {
  std::vector<std::string> kv = s.sim_set;
  // the aperture stays closed, so the radius does not matter; the first run's keeps the spec valid
  kv.insert(kv.end(), {"geometry.aperture_radius_d=" + num(s.radii_d.front()), "run.open_aperture=false",
                       "run.discharge_time=0", "run.threads=" + std::to_string(threads), "stream.enabled=false",
                       "io.state_file=" + state_file, "io.progress_seconds=10"});
  if (!progress_file.empty()) kv.push_back("io.progress_file=" + progress_file);
  return sim_command(s, kv);
}

}  // namespace siloflow::study
