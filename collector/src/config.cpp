#include "siloflow/collector/config.hpp"

namespace siloflow::collector {

const std::vector<CollectorKey>& collector_keys() {
  static const std::vector<CollectorKey> k = [] {
    std::vector<CollectorKey> v{
        common::config_key<CollectorSpec>("collect.listen", "-", "ingest endpoint the sims connect to (lossless, acknowledged)", [](CollectorSpec& s) -> auto& { return s.listen; }),
        common::config_key<CollectorSpec>("collect.fields", "-", "field updates are published here (PUB)", [](CollectorSpec& s) -> auto& { return s.fields; }),
        common::config_key<CollectorSpec>("collect.requests", "-", "analyzers ask for the current fields here (late joiners), and send controls", [](CollectorSpec& s) -> auto& { return s.requests; }),
        common::config_key<CollectorSpec>("collect.recording", "-", "HDF5 recording (appended to if it exists); empty = do not record", [](CollectorSpec& s) -> auto& { return s.recording; }),
        common::config_key<CollectorSpec>("collect.compression", "-", "deflate level 0-9 of the recorded grain arrays (0: none, fastest)", [](CollectorSpec& s) -> auto& { return s.compression; }),
        common::config_key<CollectorSpec>("collect.curve_key", "-", "CURVE key file (siloflow keygen) to bind beyond this machine", [](CollectorSpec& s) -> auto& { return s.curve_key; }),
        common::config_key<CollectorSpec>("collect.curve_clients", "-", "directory of allowed client public keys (*.pub); empty = any client holding the server key", [](CollectorSpec& s) -> auto& { return s.curve_clients; }),
        common::config_key<CollectorSpec>("collect.batch", "-", "messages taken between flushes of the recording and acknowledgements", [](CollectorSpec& s) -> auto& { return s.batch; }),
        common::config_key<CollectorSpec>("collect.exit_after_runs", "-", "exit once this many runs have ended; 0 = run until stopped", [](CollectorSpec& s) -> auto& { return s.exit_after_runs; }),
        common::config_key<CollectorSpec>("collect.exit_when_idle", "s", "exit when no message came for this long; 0 = never", [](CollectorSpec& s) -> auto& { return s.exit_when_idle; }),
        common::config_key<CollectorSpec>("collect.status_seconds", "s", "wall-clock seconds between status lines; 0 = none", [](CollectorSpec& s) -> auto& { return s.status_seconds; }),
    };
    for (auto& b : binning_keys<CollectorSpec>([](CollectorSpec& s) -> BinningSpec& { return s.binning; })) v.push_back(b);
    return v;
  }();
  return k;
}

void apply_toml(CollectorSpec& spec, std::string_view text, std::string_view origin) {
  common::apply_toml(collector_keys(), spec, text, origin, "siloflow collect --list-keys");
}

void apply_override(CollectorSpec& spec, std::string_view assignment) {
  common::apply_override(collector_keys(), spec, assignment, "siloflow collect --list-keys");
}

}  // namespace siloflow::collector
