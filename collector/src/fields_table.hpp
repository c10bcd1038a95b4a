#pragma once
// Fields as the recording stores them: every member with its dataset name and
// units (docs/hdf5-layout.md). Private to the collector: the Recorder writes
// these tables, the RecordingReader reads them.
#include <cstdint>
#include <vector>

#include "siloflow/proto/fields.hpp"

namespace siloflow::collector::fields_table {

struct RealField {
  const char* name;
  double proto::Fields::*member;
  const char* units;
};
struct IntField {
  const char* name;
  std::int64_t proto::Fields::*member;
  const char* units;
};
struct FlagField {
  const char* name;
  bool proto::Fields::*member;
};
struct RealBins {
  const char* name;
  std::vector<double> proto::Fields::*member;
  const char* units;
};
struct IntBins {
  const char* name;
  std::vector<std::int64_t> proto::Fields::*member;
};
// one field per line: a table
// clang-format off
constexpr RealField kRealFields[] = {
    {"r_half", &proto::Fields::r_half, "m"},
    {"z_half", &proto::Fields::z_half, "m"},
    {"kernel_width", &proto::Fields::kernel_width, "m"},
    {"transient_end", &proto::Fields::transient_end, "s"},
    {"averaged_time", &proto::Fields::averaged_time, "s"},
    {"W", &proto::Fields::W, "kg/s"},
    {"W_err", &proto::Fields::W_err, "kg/s"},
    {"W_grains", &proto::Fields::W_grains, "1/s"},
    {"W_grains_err", &proto::Fields::W_grains_err, "1/s"},
};
constexpr IntField kIntFields[] = {
    {"snapshots_total", &proto::Fields::snapshots_total, "1"}, {"snapshots_used", &proto::Fields::snapshots_used, "1"},
    {"crossed", &proto::Fields::crossed, "1"},                 {"outside", &proto::Fields::outside, "1"},
    {"batch_size", &proto::Fields::batch_size, "1"},           {"batches", &proto::Fields::batches, "1"},
    {"last_seq", &proto::Fields::last_seq, "1"},               {"gaps", &proto::Fields::gaps, "1"},
};
constexpr FlagField kFlagFields[] = {{"transient_done", &proto::Fields::transient_done},
                                     {"transient_auto", &proto::Fields::transient_auto}};
constexpr RealBins kRealBins[] = {
    {"vz_mean", &proto::Fields::vz_mean, "m/s"},
    {"vz_sem", &proto::Fields::vz_sem, "m/s"},
    {"vz_cov00", &proto::Fields::vz_cov00, "m^2/s^2"},
    {"density_mean", &proto::Fields::density_mean, "1/m^3 (3D) or 1/m^2 (2D)"},
    {"density_sem", &proto::Fields::density_sem, "1/m^3 (3D) or 1/m^2 (2D)"},
    {"packing_mean", &proto::Fields::packing_mean, "1"},
    {"flux_mean", &proto::Fields::flux_mean, "kg/m^2/s (3D) or kg/m/s (2D)"},
    {"flux_sem", &proto::Fields::flux_sem, "kg/m^2/s (3D) or kg/m/s (2D)"},
};
constexpr IntBins kIntBins[] = {{"count", &proto::Fields::count}, {"snapshots_with_data", &proto::Fields::snapshots_with_data}};
// clang-format on

}  // namespace siloflow::collector::fields_table
