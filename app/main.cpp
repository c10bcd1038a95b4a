// siloflow: one binary, one subcommand per pipeline stage. Errors are caught
// once here, printed as one line, and the exit status is non-zero. main owns
// the logger, the process's one ZeroMQ context, and the SIGINT/SIGTERM flag.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <exception>
#include <map>
#include <zmq.hpp>

#include "commands.hpp"

namespace {
std::atomic<bool> g_stop{false};
// The first SIGINT/SIGTERM/SIGHUP asks for a clean stop (final outputs, recording
// flushed); a second one kills at once.
extern "C" void on_signal(int sig) {
  g_stop.store(true);
  std::signal(sig, SIG_DFL);
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"siloflow " SILOFLOW_VERSION
               ": DEM of granular flow through a silo aperture, streamed and analysed live"};
  app.require_subcommand(1);
  app.set_version_flag("--version", SILOFLOW_VERSION);
  std::map<CLI::App*, siloflow::app::Command> commands;
  auto add = [&](const char* name, const char* what, siloflow::app::Command (*make)(CLI::App&)) {
    auto* sub = app.add_subcommand(name, what);
    commands[sub] = make(*sub);
  };
  add("sim", "run one silo (fill, settle, open, discharge with re-insertion), streaming snapshots to a collector",
      siloflow::app::add_sim);
  add("collect", "receive snapshots from sims: average the fields online, record HDF5, publish field updates",
      siloflow::app::add_collect);
  add("study", "a whole study: collector, analyzer and one sim per aperture radius as processes; report and plots",
      siloflow::app::add_study);
  add("analyze", "a_eff, lambda, k2, the collapse and the flow-rate laws, live or from a recording",
      siloflow::app::add_analyze);
  add("replay", "play a recording (HDF5) back into a collector", siloflow::app::add_replay);
  add("import-dump", "stream LAMMPS/LIGGGHTS text dumps (dump custom) into a collector",
      siloflow::app::add_import_dump);
  add("attach", "run LIGGGHTS/LAMMPS as a child, follow its dump into a collector, stop it once converged",
      siloflow::app::add_attach);
  add("bench", "time a steadily discharging silo; prints one JSON line", siloflow::app::add_bench);
  add("monitor", "live views of a study directory: a terminal view and an HTTP page with refreshing plots",
      siloflow::app::add_monitor);
  add("keygen", "make a CURVE key pair for endpoints beyond this machine", siloflow::app::add_keygen);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) { return app.exit(e); }
  auto log = spdlog::stderr_color_mt("siloflow");
  log->set_pattern("[%H:%M:%S] %^%l%$ %v");
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGHUP, on_signal);  // the terminal or ssh session went away: stop cleanly too
  try {
    zmq::context_t zmq_context(1);
    siloflow::app::Env env{*log, zmq_context, g_stop};
    for (auto& [sub, run] : commands)
      if (sub->parsed()) return run(env);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "siloflow: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
