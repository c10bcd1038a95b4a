#pragma once
// The subcommands of the `siloflow` binary; each adds itself to the CLI11 app
// and returns the function that runs it once the options are parsed.
#include <CLI/CLI.hpp>
#include <atomic>
#include <functional>

namespace spdlog {
class logger;
}
namespace zmq {
class context_t;
}

namespace siloflow::app {

// What main owns and hands to every subcommand: the logger, the one ZeroMQ
// context of the process, and the flag SIGINT / SIGTERM set.
struct Env {
  spdlog::logger& log;
  zmq::context_t& zmq;
  const std::atomic<bool>& stop;
};

using Command = std::function<int(Env&)>;

Command add_sim(CLI::App& app);
Command add_bench(CLI::App& app);
Command add_collect(CLI::App& app);
Command add_replay(CLI::App& app);
Command add_import_dump(CLI::App& app);
Command add_attach(CLI::App& app);
Command add_analyze(CLI::App& app);
Command add_study(CLI::App& app);
Command add_keygen(CLI::App& app);
Command add_monitor(CLI::App& app);

}  // namespace siloflow::app
