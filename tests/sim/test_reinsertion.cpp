// Re-insertion keeps the silo steady: grains are put back just above the packing,
// without overlap, and the re-inserted grains do not pile up into a column of
// rain above it (each new grain must not start above the ones still falling).
#include <gtest/gtest.h>
#include <spdlog/logger.h>

#include <algorithm>
#include <vector>

#include "siloflow/sim/driver.hpp"
#include "siloflow/sim/spec.hpp"

using namespace siloflow::sim;

TEST(Reinsertion, NewGrainsStartJustAboveThePackingWithoutOverlap) {
  SimSpec s = spec_from_preset("quick-2d");
  s.particles.count = 600;
  s.geometry.silo_radius_d = 10.0;
  s.geometry.aperture_radius_d = 3.0;
  s.run.discharge_time = 0.25;
  s.run.threads = 1;
  s.io.progress_seconds = 0;
  const double d = s.particles.diameter;
  double worst_gap = 0.0, worst_overlap = 0.0;
  std::int64_t reinserted = 0, checked_steps = 0;
  auto log = std::make_shared<spdlog::logger>("t");
  run(s, *log, [&](const Simulation& sim, const DriverState& ds) {
    if (ds.phase != Phase::discharge || sim.steps() % 200 != 0) return;
    ++checked_steps;
    const auto& p = sim.particles();
    // the packing's surface: the 2nd percentile from the top of the heights
    std::vector<double> z(p.z.begin(), p.z.end());
    std::sort(z.begin(), z.end(), std::greater<>());
    const double surface = z[std::min<std::size_t>(z.size() - 1, z.size() / 50)];
    worst_gap = std::max(worst_gap, z.front() - surface);
    for (std::size_t i = 0; i < p.size(); ++i)
      for (std::size_t j = i + 1; j < p.size(); ++j) {
        const double dist = norm(p.position(i) - p.position(j));
        // grains in the packing overlap by ~1e-3 d; a placement on top of another
        // grain would show as a large overlap
        worst_overlap = std::max(worst_overlap, (p.radius[i] + p.radius[j] - dist) / d);
      }
    reinserted = sim.counters().reinserted;
  });
  ASSERT_GT(checked_steps, 10);
  EXPECT_GT(reinserted, 50) << "too little flow to test re-insertion";
  EXPECT_LT(worst_gap, 6.0 * d) << "re-inserted grains pile up above the packing";
  EXPECT_LT(worst_overlap, 0.05) << "a grain was re-inserted onto another one";
}
