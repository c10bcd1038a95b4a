// `siloflow monitor DIR`: the live views of a study directory (study/monitor.hpp) on
// their own, for a study run elsewhere (a Slurm job, a systemd analyzer) whose
// directory this machine can read.
#include <spdlog/logger.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>

#include "checks.hpp"
#include "commands.hpp"
#include "siloflow/study/monitor.hpp"

namespace siloflow::app {

Command add_monitor(CLI::App& app) {
  struct Options {
    std::string dir = "siloflow-study", http = "127.0.0.1:8470";
    double every = 2;
    bool no_terminal = false, once = false;
  };
  auto o = std::make_shared<Options>();
  app.add_option("dir", o->dir, "the study's directory (report.json, status.json, fields.json, plots)")
      ->capture_default_str();
  app.add_option("--http", o->http, "serve the page and the JSON at HOST:PORT (PORT 0: any free port; off: no server)")
      ->capture_default_str();
  app.add_option("--every", o->every, "seconds between redraws of the terminal view")
      ->capture_default_str()
      ->check(kPositive);
  app.add_flag("--no-terminal", o->no_terminal, "no terminal view (only the HTTP server)");
  app.add_flag("--once", o->once, "print the terminal view once and exit (no server)");
  app.footer(
      "Runs until Ctrl-C. The page at / refreshes its tables and plots every 2 s from /report.json,\n"
      "/status.json and /fields.json; the analyzer's figures are at /plots/NAME.png once drawn.\n");
  return [o](Env& env) {
    if (!std::filesystem::is_directory(o->dir))
      throw std::invalid_argument(o->dir + ": no such directory (give a study's --out or an analysis's --out)");
    if (o->once) {
      std::fputs(study::study_view(o->dir).c_str(), stdout);
      return 0;
    }
    std::unique_ptr<study::HttpMonitor> http;
    if (o->http != "off") {
      http = std::make_unique<study::HttpMonitor>(o->dir, o->http);
      std::printf("monitor: serving %s\n", http->url().c_str());
      if (!http->local())
        std::fprintf(stderr,
                     "monitor: warning: --http %s listens beyond this machine: anyone who can reach it reads the "
                     "study (no password, no encryption); use 127.0.0.1 and an ssh tunnel unless that is what "
                     "you want\n",
                     o->http.c_str());
      std::fflush(stdout);
    }
    study::TerminalView view(::isatty(1));
    while (!env.stop) {
      if (!o->no_terminal) view.show(study::study_view(o->dir));
      for (int i = 0; i < o->every * 10 && !env.stop; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return 0;
  };
}

}  // namespace siloflow::app
