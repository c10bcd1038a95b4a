// Long validation (ctest label `long`): the steady flow rate of a quasi-2D silo
// against the Beverloo law. In 2D, W = C rho_b sqrt(g) (2R - k d)^(3/2), so
// W^(2/3) is a straight line in R whose intercept with the R axis is k d / 2;
// measured values of k lie between about 1 and 3 for spheres (Mankoc et al.,
// Granular Matter 9, 407, 2007; Janda et al., PRL 108, 248001, 2012).
// Runs the quick-2d grains (soft, E = 7.2e7 Pa) at five apertures; a few minutes.
#include <gtest/gtest.h>
#include <spdlog/logger.h>

#include <cmath>
#include <vector>

#include "siloflow/sim/driver.hpp"
#include "siloflow/sim/spec.hpp"

using namespace siloflow::sim;

namespace {

struct Flow {
  double rate;  // grains/s
  double err;   // standard error from 0.05 s blocks
};

Flow steady_flow(double R_d) {
  SimSpec s = spec_from_preset("quick-2d");
  s.geometry.aperture_radius_d = R_d;
  s.geometry.silo_radius_d = 30.0;
  s.particles.count = 3000;
  s.run.discharge_time = 0.6;
  s.run.threads = 1;
  s.io.progress_seconds = 0;
  const double transient = 0.1, block = 0.05;
  std::vector<double> blocks;
  double t_block = -1.0;
  std::int64_t c_block = 0;
  auto log = std::make_shared<spdlog::logger>("beverloo");
  run(s, *log, [&](const Simulation& sim, const DriverState& ds) {
    if (ds.phase != Phase::discharge || sim.time() - ds.open_time < transient) return;
    if (t_block < 0) {
      t_block = sim.time();
      c_block = sim.counters().crossed;
    } else if (sim.time() - t_block >= block) {
      blocks.push_back((sim.counters().crossed - c_block) / (sim.time() - t_block));
      t_block = sim.time();
      c_block = sim.counters().crossed;
    }
  });
  double m = 0, v = 0;
  for (double b : blocks) m += b;
  m /= blocks.size();
  for (double b : blocks) v += (b - m) * (b - m);
  v /= (blocks.size() - 1);
  return {m, std::sqrt(v / blocks.size())};
}

}  // namespace

TEST(BeverlooLong, QuasiTwoDFlowRateFollowsThreeHalvesLaw) {
  const std::vector<double> R{3.0, 4.0, 5.0, 6.0, 7.0};
  std::vector<double> y, w;
  for (double r : R) {
    const Flow f = steady_flow(r);
    std::printf("R = %.1f d: W = %.1f +- %.1f grains/s\n", r, f.rate, f.err);
    ASSERT_GT(f.rate, 0.0);
    y.push_back(std::pow(f.rate, 2.0 / 3.0));
    // error of W^(2/3): (2/3) W^(-1/3) dW, weights 1/sigma^2
    const double sy = (2.0 / 3.0) * std::pow(f.rate, -1.0 / 3.0) * std::max(f.err, 1e-3 * f.rate);
    w.push_back(1.0 / (sy * sy));
  }
  // weighted straight line y = a + b R
  double S = 0, Sx = 0, Sy = 0, Sxx = 0, Sxy = 0;
  for (std::size_t i = 0; i < R.size(); ++i) {
    S += w[i];
    Sx += w[i] * R[i];
    Sy += w[i] * y[i];
    Sxx += w[i] * R[i] * R[i];
    Sxy += w[i] * R[i] * y[i];
  }
  const double det = S * Sxx - Sx * Sx;
  const double a = (Sxx * Sy - Sx * Sxy) / det, b = (S * Sxy - Sx * Sy) / det;
  double chi2 = 0;
  for (std::size_t i = 0; i < R.size(); ++i) chi2 += w[i] * std::pow(y[i] - a - b * R[i], 2);
  const double k = 2.0 * (-a / b);  // 2R - k d = 0 at R = -a/b
  std::printf("Beverloo 2D: k = %.2f, chi2/dof = %.2f\n", k, chi2 / (R.size() - 2));
  EXPECT_GT(b, 0.0);
  EXPECT_GT(k, 0.5);
  EXPECT_LT(k, 3.5);
  EXPECT_LT(chi2 / (R.size() - 2), 4.0) << "W^(2/3) is not linear in R";
}
