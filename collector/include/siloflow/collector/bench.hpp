#pragma once
// The collector benchmark: how many grains per second one core takes through
// each stage of the collector, on synthetic snapshots of the reference silo
// (3D: N grains filling a cylinder of radius H = 10 d (N/2e4)^(1/3) to the
// height N grains pack to at solid fraction 0.6, aperture R = 3 d; 2D: a slot
// silo of half-width H = 50 d (N/1e4)^(1/2), R = 5 d, at area fraction 0.8).
// Velocities are random. "bin" covers the whole packing, so every grain is
// binned (none counted "outside"); "bin_default" uses the default region.
//   decode: proto::decode + view_snapshot (checksum and length checks; no copy)
//   bin:    RunAccumulator::add (box kernel, the paper's windows)
//   record: Recorder::write + flush (HDF5, shuffle + deflate 1) to `dir`
#include <cstdint>
#include <string>

namespace siloflow::collector {

struct CollectorBenchSpec {
  int dim = 3;
  std::int64_t particles = 20000;
  int snapshots = 200;
  std::string kernel = "box";
  int compression = 1;       // deflate level of the record stage (the collector's default)
  std::string dir = "/tmp";  // where the recording of the record stage goes (removed after)
};

struct CollectorBenchResult {
  double decode_grains_per_second = 0;
  double bin_grains_per_second = 0;
  double record_grains_per_second = 0;
  double total_grains_per_second = 0;  // the three in series, on one core
  std::int64_t bins = 0;
  double bin_default_grains_per_second = 0;  // the default region (z <= max(4R, 10d)); the rest "outside"
  std::int64_t bins_default = 0;
};

CollectorBenchResult run_collector_bench(const CollectorBenchSpec& s);

}  // namespace siloflow::collector
