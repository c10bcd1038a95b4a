#pragma once
// The subcommands of the `siloflow` binary; each adds itself to the CLI11 app
// and returns the function that runs it once the options are parsed.
#include <CLI/CLI.hpp>
#include <functional>

namespace spdlog { class logger; }

namespace siloflow::app {

using Command = std::function<int(spdlog::logger&)>;

Command add_sim(CLI::App& app);
Command add_bench(CLI::App& app);

}  // namespace siloflow::app
