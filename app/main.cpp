// siloflow: one binary, one subcommand per pipeline stage. Errors are caught
// once here, printed as one line, and the exit status is non-zero.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <map>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"siloflow " SILOFLOW_VERSION ": DEM of granular flow through a silo aperture, streamed and analysed live"};
  app.require_subcommand(1);
  app.set_version_flag("--version", SILOFLOW_VERSION);
  std::map<CLI::App*, siloflow::app::Command> commands;
  auto* sim = app.add_subcommand("sim", "run one silo (fill, settle, open, discharge with re-insertion)");
  commands[sim] = siloflow::app::add_sim(*sim);
  auto* bench = app.add_subcommand("bench", "time a steadily discharging silo; prints one JSON line");
  commands[bench] = siloflow::app::add_bench(*bench);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  auto log = spdlog::stderr_color_mt("siloflow");
  log->set_pattern("[%H:%M:%S] %^%l%$ %v");
  try {
    for (auto& [sub, run] : commands)
      if (sub->parsed()) return run(*log);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "siloflow: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
