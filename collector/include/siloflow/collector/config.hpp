#pragma once
// The collector's configuration keys: `[collect]` (endpoints, recording, exit
// rules) and `[binning]` (BinningSpec), from TOML and `--set key=value`
// (common/key_table.hpp: unknown keys and wrong types throw naming the key).
#include <string_view>
#include <vector>

#include "siloflow/collector/collector.hpp"
#include "siloflow/common/key_table.hpp"

namespace siloflow::collector {

using CollectorKey = common::ConfigKey<CollectorSpec>;
const std::vector<CollectorKey>& collector_keys();

void apply_toml(CollectorSpec& spec, std::string_view toml_text, std::string_view origin);
void apply_override(CollectorSpec& spec, std::string_view assignment);

// The [binning] keys of any spec that holds a BinningSpec (the collector's, and
// the analyzer's for rebuilding fields from a recording).
template <class Spec, class Get>
std::vector<common::ConfigKey<Spec>> binning_keys(Get get) {
  return {
      common::config_key<Spec>("binning.spacing_d", "d", "distance between bin centres in r and z", [get](Spec& s) -> auto& { return get(s).spacing_d; }),
      common::config_key<Spec>("binning.r_window_d", "d", "full width of a bin in r (paper: 1)", [get](Spec& s) -> auto& { return get(s).r_window_d; }),
      common::config_key<Spec>("binning.z_window_d", "d", "full height of a bin in z; 0 = paper: 1 (3D), 1.5 (2D)", [get](Spec& s) -> auto& { return get(s).z_window_d; }),
      common::config_key<Spec>("binning.r_max_d", "d", "last r centre; 0 = the silo radius H", [get](Spec& s) -> auto& { return get(s).r_max_d; }),
      common::config_key<Spec>("binning.z_min_d", "d", "first z centre (z = 0: the aperture plane)", [get](Spec& s) -> auto& { return get(s).z_min_d; }),
      common::config_key<Spec>("binning.z_max_d", "d", "last z centre; 0 = max(4 R, 10 d)", [get](Spec& s) -> auto& { return get(s).z_max_d; }),
      common::config_key<Spec>("binning.kernel", "-", "box (the paper's bins), lucy or gaussian (smooth coarse-graining)", [get](Spec& s) -> auto& { return get(s).kernel; }),
      common::config_key<Spec>("binning.kernel_width_d", "d", "lucy: support radius; gaussian: sigma (cut at 3 sigma)", [get](Spec& s) -> auto& { return get(s).kernel_width_d; }),
      common::config_key<Spec>("binning.batches", "-", "batch means keep between this many and twice as many batches", [get](Spec& s) -> auto& { return get(s).batches; }),
      common::config_key<Spec>("binning.min_batch_time", "s", "shortest batch of the batch-means errors (longer than the flow's correlation time); 0 = one snapshot", [get](Spec& s) -> auto& { return get(s).min_batch_time; }),
      common::config_key<Spec>("binning.transient_time", "s", "time after opening left out; < 0 = detected from the flow rate", [get](Spec& s) -> auto& { return get(s).transient_time; }),
      common::config_key<Spec>("binning.end_time", "s", "snapshots later than this after opening are left out; 0 = none", [get](Spec& s) -> auto& { return get(s).end_time; }),
      common::config_key<Spec>("binning.transient_window", "-", "snapshots per window of the automatic transient detection", [get](Spec& s) -> auto& { return get(s).transient_window; }),
      common::config_key<Spec>("binning.field_every", "-", "publish and record a run's fields every this many of its snapshots", [get](Spec& s) -> auto& { return get(s).field_every; })
  };
}

}  // namespace siloflow::collector
