#pragma once
// The error model of one run's binned fields: how the standard errors of
// different bins combine.
//
// The collector gives each bin's mean and its standard error (batch means:
// correlation in time is in the error), but not the covariance between bins.
// Bins overlap (windows d wide, centres 0.5 d apart), so neighbours share grains
// and their errors are correlated. The model: fluctuations of different grains
// are independent and grains are spread evenly within a window, so the
// correlation of two bin means is the shared measure of their windows over the
// geometric mean of their measures,
//     rho(i, j) = rho_r(i, j) rho_z(i, j),
//     rho_z = |Z_i n Z_j| / sqrt(|Z_i| |Z_j|)  (window heights; equal, so the overlap fraction),
//     rho_r = mu(R_i n R_j) / sqrt(mu(R_i) mu(R_j)),
// with r windows R_i = [max(r_i - h_r, 0), r_i + h_r) and their measure
// mu([a, b)) = pi (b^2 - a^2) (3D annuli) or 2 (b - a) (2D, both sides of the
// slot). Adjacent default bins get rho = 0.5 along either axis. Smooth kernels
// (lucy, gaussian) are treated as boxes of their support (an approximation).
// Physical correlations of the flow beyond shared grains are not in the model:
// errors of quantities that sum many bins are then lower bounds.
//
// The flow's common fluctuations: in a silo the whole field above the aperture
// speeds up and slows down together (the paper: "the velocities in the region
// above the aperture are correlated strongly"), so bins far apart are correlated
// in time too. This is the model's second part, one common mode:
//     v_i(t) = vbar_i (1 + eps(t)) + n_i(t),
//     cov(v_i, v_j) = rho(i, j) sn_i sn_j + f_i f_j s^2,   f_i = vbar_i / vbar_0,
// with s^2 = vbar_0^2 var(eps) measured from the collector's covariance of each
// bin's mean with the (0, 0) bin's (Fields::vz_cov00): c_i0 = f_i s^2 for bins
// that share no grain with (0, 0), so s^2 = sum f_i c_i0 / sum f_i^2 over them
// (clamped to [0, 0.95 s_0^2]). The grain-noise part is sn_i^2 = s_i^2 - f_i^2 s^2
// (at least 5% of s_i^2). Without vz_cov00 (older recordings), s = 0. Ratios such
// as f = v_z / v0 are then immune to the common mode, as they should be.
//
// The bins' variances s_i^2 enter smoothed: sem^2 x grain visits averaged over
// the 5 x 5 neighbouring bins, divided by the bin's own visits (the per-grain
// spread varies slowly; one bin's batch-means variance is noisy). The reported
// v_z errors stay the collector's own.
//
// A LinearForm is sum_k c_k x_k over bins k: the linearised dependence of a
// derived quantity (a derivative, an interpolated or scaled value, an integral)
// on the bin values; its variance is sum_kl c_k c_l cov(k, l).
#include <utility>
#include <vector>

#include "siloflow/proto/fields.hpp"

namespace siloflow::analyzer {

using LinearForm = std::vector<std::pair<int, double>>;  // (bin index iz * nr + ir, coefficient)

class BinCovariance {
 public:
  BinCovariance() = default;
  // `b00`: the (0, 0) bin (-1: none; no common mode then).
  BinCovariance(const proto::Fields& f, int b00);
  double correlation(int bin_a, int bin_b) const;  // of the grain noise (window overlap)
  double bin_cov(int a, int b) const;              // of the two bins' means, both parts
  double cov(const LinearForm& a, const LinearForm& b) const;
  double var(const LinearForm& a) const { return cov(a, a); }
  double noise_sd(int b) const { return sn_[b]; }  // sn_b, the grain-noise part of the bin's error

 private:
  double rho_r(int i, int j) const;
  double rho_z(int k, int l) const;
  int dim_ = 3, nr_ = 0;
  std::vector<double> r_, z_;
  double hr_ = 0, hz_ = 0;
  std::vector<double> sn_, c_;
};

}  // namespace siloflow::analyzer
