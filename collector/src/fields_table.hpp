#pragma once
// Fields as the recording stores them: every member with its dataset name and
// units (docs/hdf5-layout.md). Private to the collector: the Recorder writes
// these tables, the RecordingReader reads them.
#include <cstdint>
#include <vector>

#include "siloflow/collector/fields.hpp"

namespace siloflow::collector::fields_table {

struct RealField {
  const char* name;
  double Fields::*member;
  const char* units;
};
struct IntField {
  const char* name;
  std::int64_t Fields::*member;
  const char* units;
};
struct FlagField {
  const char* name;
  bool Fields::*member;
};
struct RealBins {
  const char* name;
  std::vector<double> Fields::*member;
  const char* units;
};
struct IntBins {
  const char* name;
  std::vector<std::int64_t> Fields::*member;
};
constexpr RealField kRealFields[] = {
    {"r_half", &Fields::r_half, "m"},
    {"z_half", &Fields::z_half, "m"},
    {"kernel_width", &Fields::kernel_width, "m"},
    {"transient_end", &Fields::transient_end, "s"},
    {"averaged_time", &Fields::averaged_time, "s"},
    {"W", &Fields::W, "kg/s"},
    {"W_err", &Fields::W_err, "kg/s"},
    {"W_grains", &Fields::W_grains, "1/s"},
    {"W_grains_err", &Fields::W_grains_err, "1/s"},
};
constexpr IntField kIntFields[] = {
    {"snapshots_total", &Fields::snapshots_total, "1"}, {"snapshots_used", &Fields::snapshots_used, "1"},
    {"crossed", &Fields::crossed, "1"},                 {"outside", &Fields::outside, "1"},
    {"batch_size", &Fields::batch_size, "1"},           {"batches", &Fields::batches, "1"},
    {"last_seq", &Fields::last_seq, "1"},               {"gaps", &Fields::gaps, "1"},
};
constexpr FlagField kFlagFields[] = {{"transient_done", &Fields::transient_done},
                                     {"transient_auto", &Fields::transient_auto}};
constexpr RealBins kRealBins[] = {
    {"vz_mean", &Fields::vz_mean, "m/s"},
    {"vz_sem", &Fields::vz_sem, "m/s"},
    {"vz_cov00", &Fields::vz_cov00, "m^2/s^2"},
    {"density_mean", &Fields::density_mean, "1/m^3 (3D) or 1/m^2 (2D)"},
    {"density_sem", &Fields::density_sem, "1/m^3 (3D) or 1/m^2 (2D)"},
    {"packing_mean", &Fields::packing_mean, "1"},
    {"flux_mean", &Fields::flux_mean, "kg/m^2/s (3D) or kg/m/s (2D)"},
    {"flux_sem", &Fields::flux_sem, "kg/m^2/s (3D) or kg/m/s (2D)"},
};
constexpr IntBins kIntBins[] = {{"count", &Fields::count}, {"snapshots_with_data", &Fields::snapshots_with_data}};

}  // namespace siloflow::collector::fields_table
