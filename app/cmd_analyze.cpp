#include <spdlog/logger.h>

#include <cstdio>

#include "commands.hpp"
#include "list_keys.hpp"
#include "siloflow/common/atomic_file.hpp"
#include "siloflow/common/text_file.hpp"
#include "siloflow/study/analyze_config.hpp"

namespace siloflow::app {
namespace {

struct AnalyzeOptions {
  study::AnalyzeConfig config_values;  // the options' own values; --config and --set apply on a copy
  std::vector<std::string> from;
  std::string config;
  std::vector<std::string> sets;
  bool no_plots = false;
  bool list_keys = false;
};

}  // namespace

Command add_analyze(CLI::App& app) {
  auto o = std::make_shared<AnalyzeOptions>();
  auto& s = o->config_values.analyzer;
  app.add_option("--fields", s.fields, "the collector's field publisher")->capture_default_str();
  app.add_option("--requests", s.requests, "the collector's request socket (late join; stop controls)")
      ->capture_default_str();
  app.add_option("--from", o->from,
                 "analyse this HDF5 recording once instead of listening to a collector (repeatable: the runs of "
                 "several recordings, e.g. a radius added by another study, analysed together)");
  app.add_option("--out", s.out, "directory for report.json, fields.json and the plots")->capture_default_str();
  app.add_flag("--no-plots", o->no_plots, "write the report only");
  app.add_flag("--stop-converged", s.stop_converged,
               "tell each run's sim to stop once its estimates have converged (thresholds: analyze.*_err keys)");
  app.add_option("--control-key", s.control_key,
                 "the collector's control key file (RECORDING.control-key): the stops of --stop-converged carry it");
  app.add_option("--exit-after-runs", s.exit_after_runs, "exit once this many runs have ended (0: until Ctrl-C)")
      ->capture_default_str();
  app.add_option("--exit-when-idle", s.exit_when_idle, "exit after this many seconds without a field update (0: never)")
      ->capture_default_str();
  app.add_option("--server-key", s.server_key,
                 "the collector's CURVE public key (file or Z85), for a remote collector");
  app.add_option("--client-key", s.client_key,
                 "this analyzer's CURVE key pair file, for a collector with an allow-list");
  app.add_option("--config", o->config, "TOML file with [analyze] and [binning] keys");
  app.add_option("--set", o->sets, "override one key: --set analyze.v0_rel_err=0.01 (repeatable; --list-keys)");
  app.add_flag("--list-keys", o->list_keys,
               "print every [analyze] and [binning] key with the value this command line runs and its meaning");
  app.footer(
      "Live (default): prints a table of every run (v_z(0,0), W, a_eff(0,0)/g with errors, convergence) and the\n"
      "study (g lambda, k2, collapse, flow-rate laws) as field updates arrive, and rewrites OUT/report.json.\n"
      "Ctrl-C writes the report and the plots and exits. --from RECORDING.h5 rebuilds every run's fields with\n"
      "the collector's binning (binning.* keys) and writes the same outputs. docs/report.md lists every key.\n");
  return [o](Env& env) {
    study::AnalyzeConfig c = o->config_values;
    if (!o->config.empty()) apply_toml(c, common::read_text_file(o->config), o->config);
    for (const auto& a : o->sets) apply_override(c, a);
    if (o->list_keys) {
      print_keys(study::analyze_keys(), c);
      return 0;
    }
    auto& spec = c.analyzer;
    if (o->no_plots) spec.plots = false;
    spec.code_version = SILOFLOW_VERSION;
    validate(c);
    if (!spec.out.empty()) common::ensure_output_dir(spec.out, "--out");  // before any work
    const auto study = o->from.empty()
                           ? analyzer::run_live(env.zmq, spec, env.log, env.stop)
                           : analyzer::run_from_recordings(o->from, study::open_recordings(c.binning, env.log), spec,
                                                           env.log, env.stop);
    if (!o->from.empty()) std::fputs(analyzer::summary_table(study).c_str(), stdout);
    if (!spec.out.empty()) env.log.info("analyzer: report in {}/report.json", spec.out);
    return 0;
  };
}

}  // namespace siloflow::app
