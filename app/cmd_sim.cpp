#include <spdlog/logger.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "commands.hpp"
#include "siloflow/sim/driver.hpp"
#include "siloflow/sim/spec.hpp"

namespace siloflow::app {
namespace {

struct SimOptions {
  std::string config;
  std::string preset;
  std::vector<std::string> sets;
  bool list_keys = false;
  bool list_presets = false;
  bool print_config = false;
};

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("--config " + path + ": cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

Command add_sim(CLI::App& app) {
  auto o = std::make_shared<SimOptions>();
  app.add_option("--config", o->config, "TOML file with the run's settings (on top of the preset, if any)");
  app.add_option("--preset", o->preset, "start from a shipped preset (--list-presets); default: quick-2d");
  app.add_option("--set", o->sets, "override one key: --set key=value (repeatable; --list-keys)");
  app.add_flag("--list-keys", o->list_keys, "print every configuration key with unit, default and meaning");
  app.add_flag("--list-presets", o->list_presets, "print the shipped presets");
  app.add_flag("--print-config", o->print_config, "print the resolved configuration as TOML and exit");
  app.footer("Without --config or --preset the quick-2d preset runs: a small quasi-2D silo, a minute or two.");
  return [o](spdlog::logger& log) {
    if (o->list_keys) {
      sim::SimSpec defaults;
      for (const auto& k : sim::config_keys())
        std::printf("%-28s %-8s %-8s default %-14s %s\n", k.name.c_str(), k.type.c_str(),
                    ("[" + k.unit + "]").c_str(), k.show(defaults).c_str(), k.doc.c_str());
      return 0;
    }
    if (o->list_presets) {
      for (const auto& n : sim::preset_names()) std::printf("%s\n", n.c_str());
      return 0;
    }
    sim::SimSpec spec;
    if (!o->preset.empty() || o->config.empty()) spec = sim::spec_from_preset(o->preset.empty() ? "quick-2d" : o->preset);
    if (!o->config.empty()) sim::apply_toml(spec, read_file(o->config), o->config);
    for (const auto& s : o->sets) sim::apply_override(spec, s);
    sim::validate(spec);
    if (o->print_config) {
      std::printf("%s", sim::to_toml(spec).c_str());
      return 0;
    }
    sim::run(spec, log);
    return 0;
  };
}

}  // namespace siloflow::app
