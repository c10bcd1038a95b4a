#pragma once
// AnalysisSpec: how the analyzer estimates (the `[analyze]` keys that are not
// about sockets). Validated by validate(); lengths in the units named.
#include <cstdint>

namespace siloflow::analyzer {

struct AnalysisSpec {
  // d v_z / d z by a local polynomial along z (run_analysis.hpp)
  double derivative_window = 0.75;  // window length / R (at the aperture plane: one-sided, [0, window])
  int derivative_degree = 2;        // polynomial degree 1..3 (2: the one-sided derivative has O(w^2) bias)
  double aeff_r_max = 3.0;          // a_eff field computed for r <= this * R
  // radial profile v_z(r,0)/v_z(0,0) = (1 - (r/R_r)^2)^nu fitted on 0 < r/R_r <= nu_x_max
  double nu_x_max = 0.8;
  // the collapse (study.hpp): a master curve in (r/R_r, z/R_z) through every run's bins
  double collapse_r_max = 0.8;  // bins with r / R_r <= this (the profile is steep at the aperture edge)
  double collapse_z_max = 2.0;  // and z / R <= this
  int collapse_degree_r = 3;    // master curve: polynomial of this degree in (r/R_r)^2
  int collapse_degree_z = 3;    // and of this degree in z/R_z
  double k2_scan_min = -3.0, k2_scan_max = 3.0, k2_scan_step = 0.05;
  // convergence
  double v0_rel_err = 0.02;          // a run has converged when err(v_z(0,0)) / |v_z(0,0)| is below this,
  double W_rel_err = 0.03;           // err(W) / W below this,
  std::int64_t min_batches = 16;     // and its errors come from at least this many batches
  std::int64_t min_snapshots = 100;  // of at least this many snapshots used (batch means need batches longer
                                     // than the correlation time: 100 snapshots make batches of >= 3)
  double g_lambda_rel_err = 0.05;    // the study: err(g lambda) / g lambda below this
  double k2_abs_err = 0.5;           // and err(k2) below this
};

// Throws std::invalid_argument "analyze.<key> = value: must be ..." for bad values.
void validate(const AnalysisSpec& s);

}  // namespace siloflow::analyzer
