#pragma once
// BinningSpec: the validated description of how a collector averages one run
// (SPEC section 1). Lengths are in grain diameters d; the grid itself is built
// per run from this spec and the run's RunInfo (d, R, H, dim).
#include <string>

namespace siloflow::collector {

struct BinningSpec {
  double spacing_d = 0.5;        // distance between bin centres in r and z / d
  double r_window_d = 1.0;       // full width of a bin in r / d (paper: r-0.5d <= r' < r+0.5d)
  double z_window_d = 0.0;       // full height of a bin in z / d; 0 = paper: d in 3D, 1.5 d in 2D
  double r_max_d = 0.0;          // last r centre / d; 0 = the silo radius H
  double z_min_d = 0.0;          // first z centre / d (z = 0 is the aperture plane)
  double z_max_d = 0.0;          // last z centre / d; 0 = max(4 R, 10 d)
  std::string kernel = "box";    // box (the paper's bins) | lucy | gaussian
  double kernel_width_d = 1.0;   // lucy: support radius c; gaussian: sigma (cut at 3 sigma) / d
  int batches = 16;              // batch means keep between this many and twice as many batches
  double min_batch_time = 0.0;   // [s] shortest batch (simulated time): batches start this long, not one
                                 // snapshot, so that they outlast the flow's correlation time; 0 = one snapshot
  double transient_time = -1.0;  // [s] after opening left out; < 0 = detected automatically
  double end_time = 0.0;         // [s] after opening: later snapshots are left out; 0 = none (with the
                                 // transient_time, a window of the run: halves of a run test its errors)
  int transient_window = 5;      // snapshots per window for the automatic detection
  int field_every = 10;          // publish the fields every this many snapshots of a run
};

// Throws std::invalid_argument "binning.<key> = value: must be ..." for bad values.
void validate(const BinningSpec& s);

}  // namespace siloflow::collector
