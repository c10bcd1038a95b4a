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
// A LinearForm is sum_k c_k x_k over bins k: the linearised dependence of a
// derived quantity (a derivative, an interpolated or scaled value, an integral)
// on the bin values; its variance is sum_kl c_k c_l rho(k, l) s_k s_l with s the
// bins' standard errors.
#include <utility>
#include <vector>

#include "siloflow/collector/fields.hpp"

namespace siloflow::analyzer {

using LinearForm = std::vector<std::pair<int, double>>;  // (bin index iz * nr + ir, coefficient)

class BinCovariance {
 public:
  BinCovariance() = default;
  explicit BinCovariance(const collector::Fields& f);
  double correlation(int bin_a, int bin_b) const;
  double cov(const LinearForm& a, const LinearForm& b, const std::vector<double>& sem) const;
  double var(const LinearForm& a, const std::vector<double>& sem) const { return cov(a, a, sem); }

 private:
  double rho_r(int i, int j) const;
  double rho_z(int k, int l) const;
  int dim_ = 3, nr_ = 0;
  std::vector<double> r_, z_;
  double hr_ = 0, hz_ = 0;
};

}  // namespace siloflow::analyzer
