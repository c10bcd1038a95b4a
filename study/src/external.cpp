#include "siloflow/study/external.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <stdexcept>

#include "siloflow/study/plate_stl.hpp"
#include "siloflow/study/spec.hpp"

namespace siloflow::study {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& m) { throw std::invalid_argument(m); }

std::string num(double v) { return fmt::format("{:.17g}", v); }

// The -var names the study gives every run (external.vars may not reuse them).
const std::vector<std::string>& study_vars() {
  static const std::vector<std::string> v{"R", "R_d", "H", "d", "dump", "plate", "tdis", "run_id", "here", "stopfile"};
  return v;
}

bool valid_name(const std::string& n) {
  if (n.empty() || !(std::isalpha(static_cast<unsigned char>(n[0])) || n[0] == '_')) return false;
  return std::all_of(n.begin(), n.end(),
                     [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

}  // namespace

const std::vector<EngineModel>& engine_models() {
  static const std::vector<EngineModel> t{
      {"siloflow", "siloflow's own DEM (the [sim] keys)", {}},
      {"liggghts", "LIGGGHTS 3.x (Debian: liggghts), its input given by external.input", {"liggghts"}},
      {"lammps", "LAMMPS with the GRANULAR package (lmp), its input given by external.input", {"lmp"}},
  };
  return t;
}

const EngineModel& find_engine_model(std::string_view name) {
  for (const auto& m : engine_models())
    if (m.name == name) return m;
  std::vector<std::string_view> known;
  for (const auto& m : engine_models()) known.push_back(m.name);
  fail(fmt::format("study.engine = \"{}\": unknown engine (known: {})", name, fmt::join(known, ", ")));
}

bool is_external(const StudySpec& s) { return s.engine != "siloflow"; }

void validate_external(const StudySpec& s) {
  find_engine_model(s.engine);
  const ExternalSpec& e = s.external;
  if (!is_external(s)) {
    if (!e.input.empty())
      fail(fmt::format("external.input = \"{}\": set study.engine (liggghts, lammps) for an external code's runs",
                       e.input));
    return;
  }
  if (e.input.empty())
    fail(fmt::format("external.input: study.engine = \"{}\" needs the engine's input file ([external] input = ...)",
                     s.engine));
  if (!fs::is_regular_file(e.input)) fail(fmt::format("external.input = \"{}\": no such file", e.input));
  if (!s.sim_set.empty())
    fail(fmt::format("[sim] keys ({}) do not apply to study.engine = \"{}\": its input sets the physics", s.sim_set[0],
                     s.engine));
  if (s.shared_fill)
    fail(fmt::format("study.shared_fill = true: not for study.engine = \"{}\" (its input fills the silo)", s.engine));
  if (e.dim != 2 && e.dim != 3) fail(fmt::format("external.dim = {}: must be 2 or 3", e.dim));
  if (!(e.d > 0 && std::isfinite(e.d))) fail(fmt::format("external.d = {}: must be > 0 (metres)", e.d));
  const double R_max = *std::max_element(s.radii_d.begin(), s.radii_d.end());
  if (!(e.silo_radius_d > R_max && std::isfinite(e.silo_radius_d)))
    fail(fmt::format("external.silo_radius_d = {}: must exceed the largest radius of study.radii_d, {} d",
                     e.silo_radius_d, R_max));
  if (!(e.density > 0 && std::isfinite(e.density))) fail(fmt::format("external.density = {}: must be > 0", e.density));
  if (!(e.gravity > 0 && std::isfinite(e.gravity))) fail(fmt::format("external.gravity = {}: must be > 0", e.gravity));
  if (!(e.dt > 0 && std::isfinite(e.dt)))
    fail(
        fmt::format("external.dt = {}: give the engine's time step in seconds (> 0): it turns the dump's "
                    "timesteps into times",
                    e.dt));
  if (e.center.size() != 3 || !std::all_of(e.center.begin(), e.center.end(), [](double v) { return std::isfinite(v); }))
    fail(fmt::format("external.center: must be [x, y, z] in metres, not {} numbers", e.center.size()));
  if (e.open_step < 0) fail(fmt::format("external.open_step = {}: must be >= 0", e.open_step));
  if (e.mpi_ranks < 1 || e.mpi_ranks > 100000)
    fail(fmt::format("external.mpi_ranks = {}: must be in [1, 100000] (1: no mpirun)", e.mpi_ranks));
  if (e.mpi_ranks > 1 && e.mpirun.empty()) fail("external.mpirun = \"\": name the MPI launcher (mpirun, srun, ...)");
  if (!(e.stop_grace > 0 && std::isfinite(e.stop_grace)))
    fail(fmt::format("external.stop_grace = {}: must be > 0 seconds", e.stop_grace));
  if (e.stop_file.find('/') != std::string::npos)
    fail(fmt::format("external.stop_file = \"{}\": a file name in the run's directory, without '/'", e.stop_file));
  if (e.dump.empty() || e.dump.find('/') != std::string::npos)
    fail(fmt::format("external.dump = \"{}\": a file name in the run's directory, without '/'", e.dump));
  if (!e.command.empty() && e.command.front().empty()) fail("external.command: its first word is empty");
  for (const auto& kv : e.vars) {
    const auto eq = kv.find('=');
    const std::string name = kv.substr(0, eq);
    if (eq == std::string::npos || !valid_name(name))
      fail(fmt::format("external.vars: \"{}\": expected NAME=VALUE with NAME a variable name", kv));
    if (std::find(study_vars().begin(), study_vars().end(), name) != study_vars().end())
      fail(fmt::format("external.vars: {} is given by the study to every run ({})", name,
                       fmt::join(study_vars(), ", ")));
  }
}

std::vector<std::string> engine_command(const StudySpec& s, const StudyRun& run, const fs::path& run_dir) {
  const ExternalSpec& e = s.external;
  std::vector<std::string> c;
  if (e.mpi_ranks > 1) c = {e.mpirun, "-np", std::to_string(e.mpi_ranks)};
  const auto& cmd = e.command.empty() ? find_engine_model(s.engine).command : e.command;
  c.insert(c.end(), cmd.begin(), cmd.end());
  const fs::path input = fs::absolute(e.input);
  c.insert(c.end(), {"-in", input.string()});
  auto var = [&](const std::string& k, const std::string& v) { c.insert(c.end(), {"-var", k, v}); };
  var("R", num(run.R_d * e.d));
  var("R_d", num(run.R_d));
  var("H", num(e.silo_radius_d * e.d));
  var("d", num(e.d));
  var("dump", (fs::absolute(run_dir) / e.dump).string());
  if (e.dim == 3) var("plate", (fs::absolute(run_dir) / "plate.stl").string());
  var("tdis", num(s.discharge_time));
  var("run_id", run.id);
  var("here", input.parent_path().string());
  if (!e.stop_file.empty()) var("stopfile", (fs::absolute(run_dir) / e.stop_file).string());
  for (const auto& kv : e.vars) var(kv.substr(0, kv.find('=')), kv.substr(kv.find('=') + 1));
  return c;
}

std::vector<std::string> attach_arguments(const StudySpec& s, const StudyRun& run, const std::string& endpoint,
                                          const fs::path& run_dir, const std::string& progress_file) {
  const ExternalSpec& e = s.external;
  std::vector<std::string> a{"attach",
                             "--dump",
                             (run_dir / e.dump).string(),
                             "--workdir",
                             run_dir.string(),
                             "--log",
                             (run_dir / "engine.log").string(),
                             "--dim",
                             std::to_string(e.dim),
                             "--d",
                             num(e.d),
                             "--R",
                             num(run.R_d * e.d),
                             "--H",
                             num(e.silo_radius_d * e.d),
                             "--density",
                             num(e.density),
                             "--gravity",
                             num(e.gravity),
                             "--dt",
                             num(e.dt),
                             "--center",
                             num(e.center[0]),
                             num(e.center[1]),
                             num(e.center[2]),
                             "--open-step",
                             std::to_string(e.open_step),
                             "--run-id",
                             run.id,
                             "--token-file",
                             external_token_file(run_dir).string(),
                             "--to",
                             endpoint,
                             "--connect-timeout",
                             "30",
                             "--stop-grace",
                             num(e.stop_grace)};
  if (!e.stop_file.empty()) a.insert(a.end(), {"--stop-file", (run_dir / e.stop_file).string()});
  if (!progress_file.empty())
    a.insert(a.end(), {"--progress-file", progress_file, "--discharge-time", num(s.discharge_time)});
  a.push_back("--");
  const auto c = engine_command(s, run, run_dir);
  a.insert(a.end(), c.begin(), c.end());
  return a;
}

fs::path external_token_file(const fs::path& run_dir) {
  return run_dir.parent_path() / (run_dir.filename().string() + ".token");
}

void prepare_external_run(const StudySpec& s, const StudyRun& run, const fs::path& run_dir) {
  fs::remove_all(run_dir);
  fs::create_directories(run_dir);
  const ExternalSpec& e = s.external;
  if (e.dim == 3) write_plate_stl(run_dir / "plate.stl", run.R_d * e.d, (e.silo_radius_d + 0.5) * e.d);
}

}  // namespace siloflow::study
