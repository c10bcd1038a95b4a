#include "siloflow/collector/config.hpp"

namespace siloflow::collector {

const std::vector<BinningKey>& binning_keys() {
  using common::config_key;
  using S = BinningSpec;
  // one key per line: a table
  // clang-format off
  static const std::vector<BinningKey> k{
      config_key<S>("binning.spacing_d", "d", "distance between bin centres in r and z", [](S& s) -> auto& { return s.spacing_d; }),
      config_key<S>("binning.r_window_d", "d", "full width of a bin in r (paper: 1)", [](S& s) -> auto& { return s.r_window_d; }),
      config_key<S>("binning.z_window_d", "d", "full height of a bin in z; 0 = paper: 1 (3D), 1.5 (2D)", [](S& s) -> auto& { return s.z_window_d; }),
      config_key<S>("binning.r_max_d", "d", "last r centre; 0 = the silo radius H", [](S& s) -> auto& { return s.r_max_d; }),
      config_key<S>("binning.z_min_d", "d", "first z centre (z = 0: the aperture plane)", [](S& s) -> auto& { return s.z_min_d; }),
      config_key<S>("binning.z_max_d", "d", "last z centre; 0 = max(4 R, 10 d)", [](S& s) -> auto& { return s.z_max_d; }),
      config_key<S>("binning.kernel", "-", "box (the paper's bins), lucy or gaussian (smooth coarse-graining)", [](S& s) -> auto& { return s.kernel; }),
      config_key<S>("binning.kernel_width_d", "d", "lucy: support radius; gaussian: sigma (cut at 3 sigma)", [](S& s) -> auto& { return s.kernel_width_d; }),
      config_key<S>("binning.batches", "-", "batch means keep between this many and twice as many batches", [](S& s) -> auto& { return s.batches; }),
      config_key<S>("binning.min_batch_time", "s", "shortest batch of the batch-means errors (longer than the flow's correlation time); 0 = one snapshot", [](S& s) -> auto& { return s.min_batch_time; }),
      config_key<S>("binning.transient_time", "s", "time after opening left out; < 0 = detected from the flow rate", [](S& s) -> auto& { return s.transient_time; }),
      config_key<S>("binning.end_time", "s", "snapshots later than this after opening are left out; 0 = none", [](S& s) -> auto& { return s.end_time; }),
      config_key<S>("binning.transient_window", "-", "snapshots per window of the automatic transient detection", [](S& s) -> auto& { return s.transient_window; }),
      config_key<S>("binning.field_every", "-", "publish and record a run's fields every this many of its snapshots", [](S& s) -> auto& { return s.field_every; }),
  };
  // clang-format on
  return k;
}

const std::vector<CollectorKey>& collector_keys() {
  // one key per line: a table
  // clang-format off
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
        common::config_key<CollectorSpec>("collect.max_runs", "-", "runs this collector holds; a new run beyond them is refused", [](CollectorSpec& s) -> auto& { return s.max_runs; }),
        common::config_key<CollectorSpec>("collect.exit_after_runs", "-", "exit once this many runs have ended; 0 = run until stopped", [](CollectorSpec& s) -> auto& { return s.exit_after_runs; }),
        common::config_key<CollectorSpec>("collect.exit_when_idle", "s", "exit when no message came for this long; 0 = never", [](CollectorSpec& s) -> auto& { return s.exit_when_idle; }),
        common::config_key<CollectorSpec>("collect.status_seconds", "s", "wall-clock seconds between status lines; 0 = none", [](CollectorSpec& s) -> auto& { return s.status_seconds; }),
    };
    for (auto& b : common::lift_keys(binning_keys(), &CollectorSpec::binning)) v.push_back(std::move(b));
    return v;
  }();
  // clang-format on
  return k;
}

void apply_toml(CollectorSpec& spec, std::string_view text, std::string_view origin) {
  common::apply_toml(collector_keys(), spec, text, origin, "siloflow collect --list-keys");
}

void apply_override(CollectorSpec& spec, std::string_view assignment) {
  common::apply_override(collector_keys(), spec, assignment, "siloflow collect --list-keys");
}

}  // namespace siloflow::collector
