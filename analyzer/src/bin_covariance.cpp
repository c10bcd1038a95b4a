#include "siloflow/analyzer/bin_covariance.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace siloflow::analyzer {

BinCovariance::BinCovariance(const proto::Fields& f, int b00)
    : dim_(f.dim), nr_(static_cast<int>(f.r.size())), r_(f.r), z_(f.z) {
  const bool box = f.kernel == "box" || f.kernel_width <= 0;
  hr_ = box ? f.r_half : f.kernel_width;
  hz_ = box ? f.z_half : f.kernel_width;
  const std::size_t n = f.bins();
  const int nz = static_cast<int>(z_.size());
  sn_.assign(n, 0.0);
  c_.assign(n, 0.0);
  if (f.vz_sem.size() != n) return;
  // the variances, smoothed: A = sem^2 x grain visits is about the same for
  // neighbouring bins (the per-grain spread), so its mean over the 5 x 5
  // neighbours divided by the bin's own visits estimates sem^2 with far less
  // noise than one bin's batch means (whose variance has ~B - 1 degrees of
  // freedom; weights 1/sem^2 from such noisy values bias a chi2 upwards)
  std::vector<double> var(n, 0.0);
  const bool counts = f.count.size() == n;
  for (int k = 0; k < nz; ++k)
    for (int i = 0; i < nr_; ++i) {
      const int b = k * nr_ + i;
      const double se = f.vz_sem[b];
      if (!std::isfinite(se)) continue;
      if (!counts || f.count[b] <= 0) {
        var[b] = se * se;
        continue;
      }
      double sa = 0;
      int m = 0;
      for (int kk = std::max(0, k - 2); kk <= std::min(nz - 1, k + 2); ++kk)
        for (int ii = std::max(0, i - 2); ii <= std::min(nr_ - 1, i + 2); ++ii) {
          const int c = kk * nr_ + ii;
          if (std::isfinite(f.vz_sem[c]) && f.count[c] > 0) sa += f.vz_sem[c] * f.vz_sem[c] * f.count[c], ++m;
        }
      var[b] = sa / m / f.count[b];
    }
  for (std::size_t b = 0; b < n; ++b) sn_[b] = std::sqrt(var[b]);
  const bool have =
      b00 >= 0 && f.vz_cov00.size() == n && std::isfinite(f.vz_mean[b00]) && f.vz_mean[b00] != 0 && var[b00] > 0;
  if (!have) return;
  const double v0 = f.vz_mean[b00];
  double num = 0, den = 0;
  for (std::size_t b = 0; b < n; ++b) {
    if (correlation(static_cast<int>(b), b00) != 0) continue;  // shares grains with (0, 0)
    const double fb = f.vz_mean[b] / v0, c = f.vz_cov00[b];
    if (!std::isfinite(fb) || !std::isfinite(c)) continue;
    num += fb * c;
    den += fb * fb;
  }
  if (!(den > 0)) return;
  const double s2 = std::clamp(num / den, 0.0, 0.95 * var[b00]);
  const double s = std::sqrt(s2);
  for (std::size_t b = 0; b < n; ++b) {
    const double fb = f.vz_mean[b] / v0;
    if (!std::isfinite(fb) || !(var[b] > 0)) continue;
    c_[b] = fb * s;
    sn_[b] = std::sqrt(std::max(var[b] - c_[b] * c_[b], 0.05 * var[b]));
  }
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

double BinCovariance::bin_cov(int a, int b) const {
  const double rho = correlation(a, b);
  return (rho != 0 ? rho * sn_[a] * sn_[b] : 0.0) + c_[a] * c_[b];
}

double BinCovariance::cov(const LinearForm& a, const LinearForm& b) const {
  double s = 0, ca = 0, cb = 0;
  for (const auto& [i, ci] : a) {
    ca += ci * c_[i];
    for (const auto& [j, cj] : b) {
      if (ci == 0 || cj == 0) continue;
      const double rho = correlation(i, j);
      if (rho != 0) s += ci * cj * rho * sn_[i] * sn_[j];
    }
  }
  for (const auto& [j, cj] : b) cb += cj * c_[j];
  return s + ca * cb;
}

}  // namespace siloflow::analyzer
