#pragma once
// What several runs of one study (one dim, d, material; several R) give
// together (SPEC section 1). Every estimate carries its error or a note saying
// why it cannot be given (Estimate).
//
// Size scaling of v_z(0,0): weighted least squares of y_i = v0_i^2 (error
// 2 |v0_i| err v0_i) against R_i: y = a R + b, so g lambda = a and k2 = b / (a d)
// (the line meets the R axis at R = -k2 d). Errors by propagation through the
// covariance of (a, b): dk2/da = -b / (a^2 d), dk2/db = 1 / (a d). lambda =
// g lambda / g. Goodness of fit: chi2 / dof, dof = runs - 2; beside it the value
// chi2 / dof has on average when the v0 errors are right but come from few batches
// (fit_chi2_expected, fit.hpp: 1.4 for 8 batches), which is what to compare it with.
// (The collapse's bin variances are smoothed over 5 x 5 bins, bin_covariance.hpp,
// so many batches' worth enter each: its chi2/dof is compared with 1.)
//
// The collapse at a given k2 (a master-curve fit): every run's f = v_z / v0
// at its bins with r/R_r <= collapse_r_max and z <= collapse_z_max R (the set of
// bins is the same for every k2 of the scan, so the quality is a smooth
// function of k2; y = z / R_z moves with k2), taking per run only
// the sublattice of bins whose windows are disjoint (r = 0, d, 2d ...; z = 0,
// dh, 2dh ...), so their own errors are independent; (0, 0), where f = 1 by
// definition, is left out. One smooth master curve
//     F(x, y) = 1 + sum_{a <= pr, b <= pz, (a,b) != (0,0)} c_ab x^(2a) y^b,
//     x = r / R_r, y = z / R_z, R_z = R + k2 d,
// is fitted to all runs at once by generalised least squares. The covariance of
// one run's f is diagonal (the bins' own errors / |v0|) plus a rank-one part:
// the error of v0 moves all of that run's f together (df = -f dv0 / v0); it is
// inverted by Sherman-Morrison. The collapse quality is chi2 / dof of this fit
// (dof = bins - parameters, at least as many as the parameters or no estimate):
// about 1 when all runs lie on one curve within their errors, larger when they
// spread (or when the polynomial cannot follow f).
//
// k2 from the collapse: the k2 of the scan [k2_scan_min, k2_scan_max] (step
// k2_scan_step) with the least chi2, refined by a parabola through its
// neighbours; its error where chi2(k2) = chi2_min + max(1, quality_min) (the
// Delta chi2 = 1 rule, widened by the quality when the curves scatter more than
// their errors).
//
// lambda from the slope: the collapsed f(0, y) of all runs (the r = 0 column,
// y = z / R_z with the fitted k2) for 0 < y <= derivative_window, fitted by
// f = 1 + s y + c y^2 (f(0,0) = 1 exactly; covariance within a run from
// BinCovariance, the v0 error included); lambda = -1 / s. The error of s adds
// the part from the error of k2 (ds/dk2 by finite difference) in quadrature. The boundary
// condition a_eff(0,0) = -g is the statement lambda(slope) = g lambda / g; the
// report gives their difference in standard errors (boundary_condition_pull).
//
// Flow-rate laws, with W from the crossings:
//  - Beverloo W = C rho sqrt(g) (R - k d)^(D - 1/2): linear in R after
//    y = W^(1/(D - 1/2)) = (C rho sqrt g)^(1/(D-1/2)) (R - k d), so a line fit
//    gives C and k with propagated errors;
//  - the paper's law W = C1 rho sqrt(g) R_r^(D-1) R_z^(1/2): C1 by weighted least
//    squares through the origin at the fitted k2; its error adds the k2 error
//    (dC1/dk2 by finite difference) in quadrature.
//  rho is the grain density in 3D, and in quasi-2D the grain mass per area of
//  its disc, (2/3) rho d, so that W is in kg/s in both; a bulk-density
//  convention divides C and C1 by the packing fraction (flow_rho in the report).
//
// The radial exponent nu of the study: the weighted mean of the runs' nu.
//
// Runs of another dimension or grain size than the first run are left out
// (with a note); runs that are not flowing take part in nothing.
#include <vector>

#include "siloflow/analyzer/analysis_spec.hpp"
#include "siloflow/analyzer/estimate.hpp"
#include "siloflow/analyzer/run_analysis.hpp"

namespace siloflow::analyzer {

struct CollapseQuality {
  double chi2 = 0;
  int dof = 0;
  double per_dof() const { return dof > 0 ? chi2 / dof : kNaN; }
};

struct StudyAnalysis {
  int dim = 0;
  double d = 0, rho = 0, g = 0;
  std::vector<RunAnalysis> runs;  // all runs given, in order of R
  Estimate g_lambda, k2, lambda;
  double cov_g_lambda_k2 = kNaN;
  double fit_chi2 = kNaN;
  int fit_dof = 0;
  double fit_chi2_expected = kNaN;  // its mean for right errors from the runs' batches (expected_chi2_per_dof)
  Estimate collapse_chi2_per_dof;   // value only (no error)
  int collapse_dof = 0;
  Estimate collapse_k2;
  // Where the scaling form holds: the collapse at the fitted k2 over z <= h R for
  // h = 1/2, 1, 2 (r <= collapse_r_max R_r as above); a height with too few bins is left out.
  struct HeightCollapse {
    double z_max_R;
    double chi2_per_dof;
    int dof;
  };
  std::vector<HeightCollapse> collapse_by_height;
  std::vector<double> scan_k2, scan_chi2_per_dof;
  Estimate slope_f_z00, lambda_from_slope, boundary_condition_pull;
  Estimate beverloo_C, beverloo_k;
  double beverloo_chi2 = kNaN;
  int beverloo_dof = 0;
  Estimate C1;
  double C1_chi2 = kNaN;
  int C1_dof = 0;
  double flow_rho = kNaN;
  Estimate nu;
  bool converged = false;
  std::string convergence;
  std::vector<std::string> notes;
};

StudyAnalysis analyze_study(std::vector<RunAnalysis> runs, const AnalysisSpec& spec);

// The collapse quality of the given runs at k2, on the grid the study uses (the
// point set fixed for the scan range of `spec`).
CollapseQuality collapse_quality(const std::vector<RunAnalysis>& runs, double k2, const AnalysisSpec& spec);

}  // namespace siloflow::analyzer
