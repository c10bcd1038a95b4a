#include <spdlog/logger.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "commands.hpp"
#include "list_keys.hpp"
#include "siloflow/collector/collector.hpp"
#include "siloflow/collector/config.hpp"
#include "siloflow/collector/recording.hpp"
#include "siloflow/common/text_file.hpp"

namespace siloflow::app {
namespace {

struct CollectOptions {
  collector::CollectorSpec spec;
  std::string config;
  std::vector<std::string> sets;
  bool no_record = false;
  bool list_keys = false;
};

}  // namespace

Command add_collect(CLI::App& app) {
  auto o = std::make_shared<CollectOptions>();
  auto& s = o->spec;
  app.add_option("--listen", s.listen, "endpoint the sims stream to (lossless, acknowledged)")->capture_default_str();
  app.add_option("--fields", s.fields, "endpoint where field updates are published")->capture_default_str();
  app.add_option("--requests", s.requests, "endpoint where analyzers ask for the current fields")
      ->capture_default_str();
  app.add_option("--record", s.recording, "HDF5 recording; appended to if it exists")->capture_default_str();
  app.add_flag("--no-record", o->no_record, "do not record (fields only)");
  app.add_option("--control-key", s.control_key_file,
                 "write the key that controls (an analyzer's stop) must carry to this file, 0600 (default: "
                 "RECORDING.control-key)");
  app.add_option("--curve-key", s.curve_key, "CURVE key file (siloflow keygen), needed to bind beyond this machine");
  app.add_option("--curve-clients", s.curve_clients,
                 "with --curve-key: admit only clients whose public key (*.pub) is in this directory");
  app.add_option("--max-runs", s.max_runs, "runs this collector holds; a run_start of a new run beyond them is refused")
      ->capture_default_str();
  app.add_option("--exit-after-runs", s.exit_after_runs, "exit once this many runs have ended (0: until Ctrl-C)")
      ->capture_default_str();
  app.add_option("--exit-when-idle", s.exit_when_idle, "exit after this many seconds without a message (0: never)")
      ->capture_default_str();
  app.add_option("--config", o->config, "TOML file with [collect] and [binning] keys");
  app.add_option("--set", o->sets, "override one key: --set binning.spacing_d=0.25 (repeatable; --list-keys)");
  app.add_flag("--list-keys", o->list_keys,
               "print every [collect] and [binning] key with the value this command line runs and its meaning");
  app.footer(
      "Defaults listen on this machine only; binning follows the paper (windows d x d in 3D, d x 1.5 d in 2D,\n"
      "centres 0.5 d apart). Ctrl-C flushes the recording and exits.\n");
  return [o](Env& env) {
    collector::CollectorSpec spec = o->spec;
    if (!o->config.empty()) collector::apply_toml(spec, common::read_text_file(o->config), o->config);
    for (const auto& a : o->sets) collector::apply_override(spec, a);
    if (o->list_keys) {
      print_keys(collector::collector_keys(), spec);
      return 0;
    }
    if (o->no_record) spec.recording.clear();
    collector::prepare_recording_process();  // a full disk: a clean error exit, not a signal
    const auto st = collector::run_collector(env.zmq, spec, env.log, env.stop);
    env.log.info(
        "collector: {} messages, {} snapshots ({} grains binned), {} runs ({} ended), {} field updates, "
        "{} bad messages, {} out of order (sent again), {} missing",
        st.messages, st.snapshots, st.grains_binned, st.runs, st.runs_ended, st.field_updates, st.bad_messages,
        st.out_of_order, st.gaps);
    return 0;
  };
}

}  // namespace siloflow::app
