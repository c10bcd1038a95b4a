// Re-insertion keeps the silo steady: grains are put back just above the packing,
// without overlap, and the re-inserted grains do not pile up into a column of
// rain above it (each new grain must not start above the ones still falling),
// also when the rain is dense.
#include <gtest/gtest.h>
#include <spdlog/logger.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "siloflow/sim/driver.hpp"
#include "siloflow/sim/spec.hpp"

using namespace siloflow::sim;

// A monodisperse quasi-2D silo (walls at +-H, slot half-width R, in d) settled briefly and
// discharged for `discharge` s on one thread, not streamed.
SimSpec fast_2d_silo(std::int64_t grains, double H_d, double R_d, double discharge) {
  SimSpec spec = spec_from_preset("quick-2d");
  spec.particles.count = grains;
  spec.particles.polydispersity = 0.0;
  spec.geometry.silo_radius_d = H_d;
  spec.geometry.aperture_radius_d = R_d;
  spec.run.settle_time = 0.1;
  spec.run.discharge_time = discharge;
  spec.run.threads = 1;
  spec.stream.enabled = false;
  spec.io.progress_seconds = 0;
  return spec;
}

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

// A wide quasi-2D silo discharging fast (R = 12 d of H = 60 d, the whole packing through the
// aperture every ~0.4 s): re-inserted grains rain densely onto the packing. The insertion height
// is the packing's top at the opening and stays there, so the packing keeps its height. (When it
// was taken afresh at each re-insertion as the highest grain touching another, touching grains of
// the rain itself raised it: here the top climbed ~10 d in 0.5 s, in the 2D lab silo at R = 25 d
// from 130 d to 390 d in 1 s, and the packing below thinned.)
TEST(Reinsertion, FastDischargeKeepsTheInsertionHeightAndThePackingHeight) {
  const SimSpec spec = fast_2d_silo(2500, 60.0, 12.0, 0.5);
  const double d = spec.d();
  auto log = std::make_shared<spdlog::logger>("t");
  double top_at_open = -1, insert = -1, z99_end = 0;
  bool insert_moved = false;
  std::int64_t k = 0;
  auto z99 = [](const Simulation& sim) {
    std::vector<double> z(sim.particles().z.begin(), sim.particles().z.end());
    std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(0.99 * z.size()), z.end());
    return z[static_cast<std::size_t>(0.99 * z.size())];
  };
  RunHooks hooks;
  hooks.on_step = [&](const Simulation& sim, const DriverState& ds) {
    if (ds.phase != Phase::discharge) return;
    if (top_at_open < 0) {
      const auto& z = sim.particles().z;
      top_at_open = *std::max_element(z.begin(), z.end());  // settled: no grain in the air
    }
    if (sim.insertion_height() > 0) {
      if (insert < 0) insert = sim.insertion_height();
      insert_moved = insert_moved || sim.insertion_height() != insert;
    }
    if (++k % 2000 == 0) z99_end = z99(sim);
  };
  const RunSummary sum = run(spec, *log, hooks);
  ASSERT_GT(sum.flow_rate_grains, 4000.0) << "not the fast discharge this test is about";
  ASSERT_GT(insert, 0.0) << "no grain was re-inserted";
  EXPECT_FALSE(insert_moved);
  EXPECT_NEAR(insert, top_at_open, 2.0 * d);
  EXPECT_LT(z99_end, top_at_open + 5.0 * d) << "the top of the packing rose from " << top_at_open / d << " d";
}

// A narrow quasi-2D silo with a wide slot (R = 10 d of H = 25 d): the packing's top sinks at
// ~0.2 m/s, as the top of the paper-2d-lab silo at R = 25 d does. A grain put back at rest
// 0.5-1.5 d above the packing needs ~14 ms to fall its first diameter, while ~170 more arrive;
// the band filled, grains waited below the silo for a place and the search for one slowed the
// sim 20-fold. Put back moving with the packing's top layer, each grain clears the band as the
// grains below it sink, and every grain is placed when it leaves.
TEST(Reinsertion, GrainsArePlacedAsFastAsTheyLeaveAndJoinThePackingAtItsSpeed) {
  const SimSpec spec = fast_2d_silo(2000, 25.0, 10.0, 0.4);
  const double d = spec.d();
  const double z_exit = -spec.run.exit_depth_d * d;
  auto log = std::make_shared<spdlog::logger>("t");
  std::size_t most_waiting = 0;
  double top_speed_sum = 0.0, new_speed_sum = 0.0;
  std::int64_t samples = 0, k = 0;
  RunHooks hooks;
  hooks.on_step = [&](const Simulation& sim, const DriverState& ds) {
    if (ds.phase != Phase::discharge) return;
    const auto& p = sim.particles();
    std::size_t waiting = 0;
    for (double z : p.z) waiting += z < z_exit;
    most_waiting = std::max(most_waiting, waiting);
    const double top = sim.insertion_height();
    if (top <= 0 || ++k % 500 != 0 || sim.time() - ds.open_time < 0.15) return;
    // the packing's top layer, 3-8 d below the insertion height
    double vt = 0;
    int nt = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (p.z[i] > top - 8 * d && p.z[i] < top - 3 * d) {
        vt += p.vz[i];
        ++nt;
      }
    if (nt == 0) return;
    top_speed_sum += vt / nt;
    new_speed_sum += sim.reinsertion_velocity();
    ++samples;
  };
  const RunSummary sum = run(spec, *log, hooks);
  ASSERT_GT(sum.flow_rate_grains, 8000.0) << "not the fast discharge this test is about";
  ASSERT_GT(samples, 10);
  const double top_speed = top_speed_sum / samples, new_speed = new_speed_sum / samples;
  ASSERT_LT(top_speed, -0.1) << "the packing's top barely sinks: not the case this test is about";
  EXPECT_NEAR(new_speed, top_speed, 0.25 * std::fabs(top_speed))
      << "grains put back at another speed than the packing's top";
  EXPECT_LE(most_waiting, 3u) << "grains waited below the silo for a place";
}
