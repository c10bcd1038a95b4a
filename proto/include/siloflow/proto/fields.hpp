#pragma once
// Fields: the averaged state of one run as the collector publishes and records
// it. Bins are row-major, index iz * nr + ir, centres r[ir], z[iz]. A value with
// no data (no snapshot had a grain in the bin, or fewer than two batches for an
// error) is NaN in the arrays; reports built from them must say so, not print NaN.
#include <cstdint>
#include <string>
#include <vector>

namespace siloflow::proto {

struct Fields {
  std::string run_id;
  int dim = 3;
  // grid
  std::vector<double> r, z;       // bin centres [m]
  double r_half = 0, z_half = 0;  // half width / half height of a bin window [m] (box kernel)
  std::string kernel = "box";
  double kernel_width = 0;  // [m]
  // per bin
  std::vector<double> vz_mean, vz_sem;  // v_z [m/s]: mean over snapshots of the per-snapshot bin mean
  std::vector<double> vz_cov00;         // [m^2/s^2] covariance of each bin's v_z mean with that of the bin at
                                        // r = 0, z = 0 (batch means; the flow's common fluctuations); empty if
                                        // the grid has no such bin or the source predates it
  std::vector<double> density_mean, density_sem;  // grains per m^3 (3D) or per m^2 (2D, the y = 0 plane)
  std::vector<double> packing_mean;               // solid (3D) or area (2D) fraction
  std::vector<double> flux_mean, flux_sem;        // mass flux density sum(m v_z)/V [kg/m^2/s] (3D) or [kg/m/s] (2D)
  std::vector<std::int64_t> count;                // grain visits summed over the snapshots used
  std::vector<std::int64_t> snapshots_with_data;  // snapshots used that had a grain in the bin
  // run scalars
  std::int64_t snapshots_total = 0;  // snapshots received
  std::int64_t snapshots_used = 0;   // after the transient
  bool transient_done = false;
  bool transient_auto = true;
  double transient_end = 0;               // discharge time at which averaging began [s]
  double averaged_time = 0;               // simulated time covered by the snapshots used [s]
  double W = 0, W_err = 0;                // mass flow rate from the crossings [kg/s]
  double W_grains = 0, W_grains_err = 0;  // [grains/s]
  std::int64_t crossed = 0;               // net grains through z = 0 in the averaged time
  std::int64_t outside = 0;               // grain visits outside the binned region (snapshots used)
  std::int64_t batch_size = 0;            // snapshots per batch (batch means)
  std::int64_t batches = 0;               // complete batches
  std::int64_t last_seq = 0;              // last snapshot sequence number accumulated
  std::int64_t gaps = 0;                  // sequence numbers missing in what was received

  std::size_t bins() const { return r.size() * z.size(); }
};

// The bin at r = 0, z = 0 (the aperture centre, v_z(0,0)) of a grid with these
// centres: index k * nr with z[k] the centre within a quarter spacing of 0, and
// r[0] = 0; -1 when the grid has no such bin.
inline int aperture_centre_bin(const std::vector<double>& r, const std::vector<double>& z) {
  if (r.empty() || z.empty() || r[0] != 0.0) return -1;
  const double quarter = 0.25 * (z.size() > 1 ? z[1] - z[0] : (r.size() > 1 ? r[1] - r[0] : 0.0));
  for (std::size_t k = 0; k < z.size(); ++k)
    if (z[k] > -quarter && z[k] < quarter) return static_cast<int>(k * r.size());
  return -1;
}

}  // namespace siloflow::proto
