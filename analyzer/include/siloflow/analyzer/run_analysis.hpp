#pragma once
// What one run (one aperture radius R) gives on its own (SPEC section 1).
//
// Grid: the collector's Fields (bins row-major iz * nr + ir; z = 0 is the
// aperture plane, r = 0 the axis). v0 = v_z(0,0;R) is the bin at (0, 0) with
// its batch-means error. The run is "flowing" when v0 < 0 by more than three
// errors; otherwise nothing scaled by v0 is estimated, and the notes say so.
//
// Scaled field: f(r, z) = v_z(r, z) / v0, error by linearisation over both bins
// (BinCovariance: the bin and the (0, 0) bin share grains when they overlap).
//
// d v_z / d z: along each column r_i, a local polynomial of degree p (default 2)
// fitted by weighted least squares to the bins with z_k in a window of fixed
// length w = derivative_window * R. The window is centred on the point, but shifted
// to lie inside the region above the aperture (z >= 0): at the aperture plane it is
// the one-sided [0, w]. The polynomial in t = z - z_0 gives the value c0 and the
// derivative c1 at z_0; with p = 2 the one-sided derivative has bias O(w^2 v''')
// rather than the O(w v'') of a one-sided difference. Errors: the sandwich
// covariance of (c0, c1) under BinCovariance (fit.hpp).
//
// Effective acceleration: a_eff = v_z dv_z/dz = c0 c1, with
//     var a_eff = c1^2 var c0 + c0^2 var c1 + 2 c0 c1 cov(c0, c1)
// (c0 is the smoothed v_z at the point). a_eff(0,0)/g tests the boundary
// condition a_eff(0,0) = -g.
//
// Flow rate from the profiles: the bins of the aperture row (z = 0) whose windows
// tile r (r_i = 0, s, 2s, ... with s the window width; at r = 0 the window is
// [0, h_r)), summed while the window starts inside the aperture (r_i - h_r < R):
//     W_profile = sum_i m n_i v_i A_i,   A_i = pi((r_i+h_r)^2 - max(r_i-h_r,0)^2) (3D)
//                                          = 2((r_i+h_r) - max(r_i-h_r,0)) (2D),
// with n the number density, v_z the mean velocity, m the mean mass of a grain:
// W / W_grains from the crossings (for polydisperse grains 1 + p^2 times the mass
// of a grain of diameter d, so taking the nominal mass put W_profile 1 % low at
// p = 0.1), the mass of a grain of diameter d before any grain crossed. This is the discrete form of W = int rho v_z
// S_{D-1} r^{D-2} dr over the aperture. The tiles are disjoint: the density errors add in quadrature; the v_z part goes
// through BinCovariance, where the common mode adds coherently (var = sum (m A v)^2 var n + var(sum m A n v_z)). W_flux
// is the same sum over the mass-flux field (the mean of per-snapshot n v, so no product bias; its errors in
// quadrature).
//
// Radial profile: v_z(r,0)/v0 = (1 - (r/R_r)^2)^nu, i.e. ln f = nu ln(1 - x^2),
// x = r/R_r, fitted through the origin on the bins 0 < x <= nu_x_max with f > 0
// (errors: ln f linearised, BinCovariance).
#include <optional>
#include <string>
#include <vector>

#include "siloflow/analyzer/analysis_spec.hpp"
#include "siloflow/analyzer/bin_covariance.hpp"
#include "siloflow/analyzer/estimate.hpp"
#include "siloflow/proto/field_update.hpp"

namespace siloflow::analyzer {

// A derived value and its linearised dependence on the run's v_z bins.
struct Linearized {
  double value = 0;
  LinearForm form;
};

struct RunAnalysis {
  std::string run_id;
  int dim = 3;
  double d = 0, R = 0, R_r = 0, H = 0, rho = 0, g = 0;  // SI; R_r = R - d/2
  std::int64_t snapshots = 0, snapshots_used = 0, batches = 0;
  double averaged_time = 0;
  double transient_end = 0;  // discharge time at which averaging began [s] (NaN before)
  bool ended = false;
  bool flowing = false;
  Estimate v0, W, W_profile, W_flux, a_eff00_over_g, dvdz00, nu;
  bool converged = false;
  std::string convergence;  // what is still short of the precision asked for
  std::vector<std::string> notes;

  proto::Fields fields;                            // the run's fields as received
  int k0 = -1;                                     // z index of the aperture plane (-1: none)
  std::vector<double> f, f_err, a_eff, a_eff_err;  // per bin; NaN where not estimable

  // v_z / v0 at bin b; nullopt for an empty bin or a run that is not flowing.
  std::optional<Linearized> f_bin(int b) const;
  double cov(const LinearForm& a, const LinearForm& b) const { return error_model.cov(a, b); }

  BinCovariance error_model;
};

RunAnalysis analyze_run(const proto::FieldUpdate& update, const AnalysisSpec& spec);

}  // namespace siloflow::analyzer
