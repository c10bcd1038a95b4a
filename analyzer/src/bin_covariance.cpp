#include "siloflow/analyzer/bin_covariance.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace siloflow::analyzer {

BinCovariance::BinCovariance(const collector::Fields& f)
    : dim_(f.dim), nr_(static_cast<int>(f.r.size())), r_(f.r), z_(f.z) {
  const bool box = f.kernel == "box" || f.kernel_width <= 0;
  hr_ = box ? f.r_half : f.kernel_width;
  hz_ = box ? f.z_half : f.kernel_width;
}

double BinCovariance::rho_r(int i, int j) const {
  if (i == j) return 1.0;
  auto mu = [this](double a, double b) {
    if (b <= a) return 0.0;
    return dim_ == 3 ? std::numbers::pi * (b * b - a * a) : 2.0 * (b - a);
  };
  const double ai = std::max(r_[i] - hr_, 0.0), bi = r_[i] + hr_;
  const double aj = std::max(r_[j] - hr_, 0.0), bj = r_[j] + hr_;
  const double shared = mu(std::max(ai, aj), std::min(bi, bj));
  if (shared <= 0) return 0.0;
  return shared / std::sqrt(mu(ai, bi) * mu(aj, bj));
}

double BinCovariance::rho_z(int k, int l) const {
  if (k == l) return 1.0;
  return std::max(0.0, 1.0 - std::fabs(z_[k] - z_[l]) / (2.0 * hz_));
}

double BinCovariance::correlation(int a, int b) const {
  if (a == b) return 1.0;
  const int ia = a % nr_, ka = a / nr_, ib = b % nr_, kb = b / nr_;
  const double rz = rho_z(ka, kb);
  return rz == 0 ? 0.0 : rz * rho_r(ia, ib);
}

double BinCovariance::cov(const LinearForm& a, const LinearForm& b, const std::vector<double>& sem) const {
  double s = 0;
  for (const auto& [i, ci] : a)
    for (const auto& [j, cj] : b) {
      if (ci == 0 || cj == 0) continue;
      const double rho = correlation(i, j);
      if (rho != 0) s += ci * cj * rho * sem[i] * sem[j];
    }
  return s;
}

}  // namespace siloflow::analyzer
