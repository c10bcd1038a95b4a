#include "siloflow/sim/contact/damping.hpp"

#include <cmath>
#include <map>
#include <mutex>
#include <numbers>
#include <stdexcept>

#include "siloflow/sim/contact/find_row.hpp"

namespace siloflow::sim::contact {
namespace {

// RK4 on u'' = -u^{3/2} - c u^{1/4} u' until u returns to 0; returns -u'(end).
double integrate_restitution(double c) {
  const double h = 2e-4;
  auto acc = [c](double u, double v) {
    const double up = u > 0.0 ? u : 0.0;
    return -up * std::sqrt(up) - c * std::sqrt(std::sqrt(up)) * v;
  };
  double u = 0.0, v = 1.0;
  for (int n = 0; n < 10'000'000; ++n) {
    const double k1u = v, k1v = acc(u, v);
    const double k2u = v + 0.5 * h * k1v, k2v = acc(u + 0.5 * h * k1u, v + 0.5 * h * k1v);
    const double k3u = v + 0.5 * h * k2v, k3v = acc(u + 0.5 * h * k2u, v + 0.5 * h * k2v);
    const double k4u = v + h * k3v, k4v = acc(u + h * k3u, v + h * k3v);
    const double un = u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u);
    const double vn = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
    if (un <= 0.0 && n > 0) {
      // linear interpolation of v at the crossing u = 0
      const double s = u / (u - un);
      return -(v + s * (vn - v));
    }
    u = un;
    v = vn;
  }
  return 0.0;
}

double eta_calibrated_uncached(double e) {
  double lo = 0.0, hi = 1.0;
  while (integrate_restitution(hi) > e) hi *= 2.0;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (integrate_restitution(mid) > e ? lo : hi) = mid;
    if (hi - lo < 1e-12 * hi) break;
  }
  return 0.5 * (lo + hi) / std::sqrt(1.5);
}

// The bisection takes tens of milliseconds; a run asks for two values (grains, walls).
double eta_calibrated(double e) {
  if (e >= 1.0) return 0.0;
  static std::mutex m;
  static std::map<double, double> cache;
  std::lock_guard<std::mutex> lock(m);
  auto it = cache.find(e);
  if (it == cache.end()) it = cache.emplace(e, eta_calibrated_uncached(e)).first;
  return it->second;
}

double eta_liggghts(double e) {
  const double le = std::log(e);
  const double beta = le / std::sqrt(le * le + std::numbers::pi * std::numbers::pi);
  return -2.0 * std::sqrt(5.0 / 6.0) * beta;
}

}  // namespace

double hertz_restitution_of_c(double c) { return integrate_restitution(c); }

const std::vector<DampingModel>& damping_models() {
  static const std::vector<DampingModel> table{
      {"restitution", "calibrated: measured restitution equals the configured e", &eta_calibrated},
      {"liggghts", "LIGGGHTS/EDEM formula eta = -2 sqrt(5/6) ln e / sqrt(ln^2 e + pi^2)", &eta_liggghts},
  };
  return table;
}

const DampingModel& find_damping_model(std::string_view name) {
  return find_row(damping_models(), name, "material.damping", "model");
}

}  // namespace siloflow::sim::contact
