// `siloflow study`: the options; the supervisor is study/supervisor.hpp.
#include <cstdio>
#include <filesystem>
#include <optional>

#include "commands.hpp"
#include "list_keys.hpp"
#include "siloflow/common/atomic_file.hpp"
#include "siloflow/common/text_file.hpp"
#include "siloflow/study/spec.hpp"
#include "siloflow/study/supervisor.hpp"

namespace siloflow::app {
namespace {

struct Options {
  std::string preset = "quick-2d", config, out = "siloflow-study", http = "127.0.0.1:8470";
  std::vector<std::string> sets;
  bool list_keys = false, list_presets = false, print_config = false;
  CLI::Option* preset_opt = nullptr;
};

// The study the options name: --config, or --preset, or (with neither) `stored`
// when resuming, or the default preset; then the --set overrides.
study::StudySpec resolve(const Options& o, const std::optional<study::StudySpec>& stored) {
  study::StudySpec s;
  if (!o.config.empty())
    apply_study_toml(s, common::read_text_file(o.config), o.config);
  else if (o.preset_opt->count() == 0 && stored)
    s = *stored;
  else
    apply_study_toml(s, study::study_preset_text(o.preset), "preset " + o.preset);
  for (const auto& a : o.sets) apply_study_override(s, a);
  return s;
}

}  // namespace

Command add_study(CLI::App& app) {
  auto o = std::make_shared<Options>();
  o->preset_opt = app.add_option("--preset", o->preset, "shipped study (--list-presets)")->capture_default_str();
  app.add_option("--config", o->config,
                 "a study TOML file instead of a preset ([study], [sim...], [analyze], [binning])")
      ->excludes(o->preset_opt);
  app.add_option("--out", o->out, "directory for the recording, report.json, the plots, checkpoints and logs")
      ->capture_default_str();
  app.add_option("--set", o->sets, "override one [study] key: --set study.radii_d=[4,6,8] (repeatable)");
  app.add_option("--http", o->http, "serve the live page at HOST:PORT (PORT 0: any free port; off: none)")
      ->capture_default_str();
  app.add_flag(
      "--list-keys", o->list_keys,
      "print every [study] key with the value this command line runs (bare: the quick-2d study) and its meaning");
  app.add_flag("--list-presets", o->list_presets, "print the shipped studies");
  app.add_flag("--print-config", o->print_config, "print the resolved study as TOML and exit");
  app.footer(
      "Default: the quick-2d study, the quick-2d silo widened to H = 30 d at R = 6, 8, 10, 12 d, each run stopped "
      "once\n"
      "v_z(0,0) and W have converged or after 1.5 s of discharge, as many at once as there are cores (about 4 min on "
      "2\n"
      "cores).\n"
      "Progress is redrawn in place on a terminal, and served as a page at --http. At the end it prints g lambda and\n"
      "k2 with their errors. Ctrl-C stops the sims (checkpointed), then the analyzer (which writes the report) and\n"
      "the collector; the same command again resumes the study. Exit status: 0 done; 2 some runs failed (the report "
      "has\n"
      "their fields so far, not ended); 130 interrupted; 1 no report, every run failed, or a stage kept dying.\n");
  return [o](Env& env) {
    if (o->list_keys) {
      print_keys(study::study_keys(), resolve(*o, std::nullopt));
      return 0;
    }
    if (o->list_presets) {
      for (const auto& n : study::study_preset_names())
        std::printf("%-13s %s\n", n.c_str(), study::study_preset_summary(n).c_str());
      return 0;
    }
    const study::SupervisorOptions so{o->out, o->http, false};
    std::error_code ec;
    if (std::filesystem::exists(so.out, ec) && !std::filesystem::is_directory(so.out, ec))
      throw std::invalid_argument("--out " + so.out.string() + ": exists and is not a directory");
    const auto stored = study::stored_study(so.out);
    const study::StudySpec spec = resolve(*o, stored);
    if (stored) study::check_resumable(*stored, spec, so.out);
    validate(spec);
    if (o->print_config) {
      std::fputs(to_toml(spec).c_str(), stdout);
      return 0;
    }
    common::ensure_output_dir(so.out, "--out");  // before any work
    return study::run_study(spec, {so.out, so.http, stored.has_value()}, env.log, env.zmq, env.stop);
  };
}

}  // namespace siloflow::app
