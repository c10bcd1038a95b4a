// Silo discharges through the driver (sim::run: fill, settle, discharge with
// re-insertion), small and soft so they take seconds (the quick presets'
// grains, E = 7.2e7 Pa, fewer of them, shorter phases; dt the engine's safe
// step, 20% of the Rayleigh time of the grains).
//
// Checked at every step of the run:
//  - no grain is found outside the walls (Walls::outside, tolerance 0.01 d, and
//    crossings of the bottom plane only through the aperture; see Tracked);
//  - quasi-2D: y, vy, wx and wz are exactly 0 for every grain.
// Checked over the discharge:
//  - the flow is positive and steady: the mean flow rates of the two halves of
//    the discharge window (after an initial transient) agree within 3 standard
//    errors, estimated from the scatter of block flow rates (blocks of 0.02 s);
//  - grains are re-inserted, so the number in the silo stays within 10% of the
//    number filled in, and the driver's summary agrees with the counters.
#include <gtest/gtest.h>
#include <spdlog/logger.h>
#include <spdlog/sinks/null_sink.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <numeric>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "siloflow/sim/driver.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/spec.hpp"

namespace {

using siloflow::sim::DriverState;
using siloflow::sim::Phase;
using siloflow::sim::RunSummary;
using siloflow::sim::SimSpec;
using siloflow::sim::Simulation;

struct SiloCase {
  const char* name;
  const char* preset;
  std::int64_t grains;
  double silo_radius_d, aperture_radius_d;
  double settle_time, discharge_time;  // [s]
};

struct DischargeRecord {
  RunSummary summary;
  std::int64_t filled = 0;
  std::int64_t steps_checked = 0;
  std::int64_t outside = 0, off_plane = 0;  // grain-steps failing the checks
  std::string first_outside, first_off_plane;
  double open_time = -1.0, dt = 0.0;
  std::vector<double> t;                                  // discharge samples: time since opening [s]
  std::vector<std::int64_t> crossed;                      // net grains through z = 0 since opening
  std::int64_t min_in_silo = INT64_MAX, max_in_silo = 0;  // during the discharge
  std::int64_t reinserted = 0, left = 0, reinsert_failed = 0;
};

// Containment, followed grain by grain from step to step. Walls::outside decides
// for a grain in the silo; but a grain that has left through the aperture is
// below the bottom plane, where Walls::outside counts it as outside as soon as
// it drifts sideways beyond R (the plane extends under the whole silo). So
// each grain's crossings of z = 0 are followed too:
//  - a crossing of z = 0 (either way) must be through the aperture, rho < R + tol;
//  - a grain that went down through the aperture is exempt from the bottom-plane
//    rule (not from the side walls, rho <= H + tol) until it is back above z = 0;
//  - a jump of more than d in one step is a re-insertion: it must land inside.
struct Tracked {
  double x = 0, y = 0, z = 0;
  bool exited = false;
  bool seen = false;
};

DischargeRecord discharge(const SimSpec& spec) {
  DischargeRecord rec;
  rec.filled = spec.particles.count;
  const double d = spec.d(), tol = 0.01 * d;
  const bool q2 = spec.geometry.dim == 2;
  auto rho_of = [q2](double x, double y) { return q2 ? std::fabs(x) : std::hypot(x, y); };
  auto sink = std::make_shared<spdlog::sinks::null_sink_mt>();
  spdlog::logger log("test_silo", sink);
  std::int64_t open_crossed = 0;
  std::vector<Tracked> track(static_cast<std::size_t>(spec.particles.count));
  siloflow::sim::RunHooks hooks;
  hooks.on_step = [&](const Simulation& sim, const DriverState& ds) {
    const auto& p = sim.particles();
    const auto& w = sim.walls();
    ++rec.steps_checked;
    for (std::size_t i = 0; i < p.size(); ++i) {
      ASSERT_LT(static_cast<std::size_t>(p.id[i]), track.size()) << "unexpected grain id " << p.id[i];
      Tracked& g = track[static_cast<std::size_t>(p.id[i])];
      const double x = p.x[i], y = p.y[i], z = p.z[i];
      std::string why;
      if (g.seen && std::fabs(z - g.z) > d) {
        g.exited = false;  // re-inserted at the top
        if (w.outside(p.position(i), tol) || z < 0.0) why = "re-inserted outside the silo";
      } else {
        if (g.seen && (g.z >= 0.0) != (z >= 0.0)) {
          const double f = g.z / (g.z - z);  // crossing point of z = 0 within the step
          const double rho_cross = rho_of(g.x + f * (x - g.x), g.y + f * (y - g.y));
          if (!(w.aperture_open && rho_cross < w.R + tol))
            why = "crossed the bottom plane at rho = " + std::to_string(rho_cross) + " m";
          g.exited = z < 0.0;
        }
        if (why.empty()) {
          if (g.exited ? rho_of(x, y) > w.H + tol : w.outside(p.position(i), tol)) why = "beyond a wall";
        }
      }
      if (!why.empty() && rec.outside++ == 0) {
        std::ostringstream s;
        s << "grain " << p.id[i] << " " << why << " at step " << sim.steps() << " ("
          << (ds.phase == Phase::settle ? "settle" : "discharge") << "): x = " << x << ", y = " << y << ", z = " << z
          << " m (before: " << g.x << ", " << g.y << ", " << g.z << "), v = (" << p.vx[i] << ", " << p.vy[i] << ", "
          << p.vz[i] << ") m/s; H = " << w.H << ", R = " << w.R << " m";
        rec.first_outside = s.str();
      }
      g.x = x;
      g.y = y;
      g.z = z;
      g.seen = true;
      if (q2 && (p.y[i] != 0.0 || p.vy[i] != 0.0 || p.wx[i] != 0.0 || p.wz[i] != 0.0)) {
        if (rec.off_plane++ == 0) {
          std::ostringstream s;
          s << "grain " << p.id[i] << " at step " << sim.steps() << ": y = " << p.y[i] << ", vy = " << p.vy[i]
            << ", wx = " << p.wx[i] << ", wz = " << p.wz[i];
          rec.first_off_plane = s.str();
        }
      }
    }
    if (ds.phase == Phase::discharge) {
      if (rec.open_time < 0.0) {
        rec.open_time = ds.open_time;
        open_crossed = ds.open_crossed;
      }
      rec.dt = sim.dt();
      rec.t.push_back(sim.time() - ds.open_time);
      rec.crossed.push_back(sim.counters().crossed - open_crossed);
      const std::int64_t in_silo = sim.grains_above_aperture();
      rec.min_in_silo = std::min(rec.min_in_silo, in_silo);
      rec.max_in_silo = std::max(rec.max_in_silo, in_silo);
      rec.reinserted = sim.counters().reinserted;
      rec.left = sim.counters().left;
      rec.reinsert_failed = sim.counters().reinsert_failed;
    }
  };
  rec.summary = siloflow::sim::run(spec, log, hooks);
  return rec;
}

SimSpec silo_spec(const SiloCase& c) {
  SimSpec s = siloflow::sim::spec_from_preset(c.preset);
  s.particles.count = c.grains;
  s.geometry.silo_radius_d = c.silo_radius_d;
  s.geometry.aperture_radius_d = c.aperture_radius_d;
  s.run.settle_time = c.settle_time;
  s.run.discharge_time = c.discharge_time;
  s.run.threads = 1;
  s.io.progress_seconds = 0.0;
  siloflow::sim::validate(s);
  return s;
}

// Net grains through z = 0 in [t0, t1) of the discharge, from the samples.
std::int64_t crossed_between(const DischargeRecord& r, double t0, double t1) {
  auto at = [&](double t) {
    const auto it = std::lower_bound(r.t.begin(), r.t.end(), t);
    return it == r.t.end() ? r.crossed.back() : r.crossed[it - r.t.begin()];
  };
  return at(t1) - at(t0);
}

// Containment, in 2D and 3D: short discharges through apertures wide enough to
// flow, grains pressed against the side walls, the bottom and the rim.
void PrintTo(const SiloCase& c, std::ostream* os) {
  *os << c.name << ": " << c.grains << " grains, H " << c.silo_radius_d << " d, R " << c.aperture_radius_d << " d";
}

class SiloContainment : public ::testing::TestWithParam<SiloCase> {};

TEST_P(SiloContainment, NoGrainEverOutsideTheWalls) {
  const SiloCase& c = GetParam();
  const SimSpec spec = silo_spec(c);
  const DischargeRecord rec = discharge(spec);
  ASSERT_GT(rec.open_time, 0.0) << "the aperture never opened";
  EXPECT_EQ(rec.steps_checked, rec.summary.steps);
  EXPECT_EQ(rec.outside, 0) << rec.outside << " grain-steps outside the walls; first: " << rec.first_outside;
  // the rim was really used: grains went through the aperture
  EXPECT_GT(rec.left, 0) << "no grain left through the aperture";
}

INSTANTIATE_TEST_SUITE_P(Small, SiloContainment,
                         ::testing::Values(SiloCase{"quasi2d", "quick-2d", 300, 8.0, 3.0, 0.04, 0.06},
                                           SiloCase{"three_d", "quick-3d", 400, 4.0, 2.5, 0.04, 0.06}),
                         [](const auto& info) { return std::string(info.param.name); });

// The quasi-2D silo of the quick-2d preset, smaller: stays in the plane, and
// discharges steadily with re-insertion.
TEST(QuasiTwoDSilo, InPlaneSteadyFlowWithReinsertion) {
  const SiloCase c{"quasi2d", "quick-2d", 500, 10.0, 3.0, 0.05, 0.2};
  const SimSpec spec = silo_spec(c);
  ASSERT_EQ(spec.geometry.dim, 2);
  const DischargeRecord rec = discharge(spec);
  const RunSummary& sum = rec.summary;

  // the run went through all phases
  ASSERT_GT(rec.open_time, 0.0) << "the aperture never opened";
  ASSERT_NEAR(sum.discharge_time, c.discharge_time, 2.0 * rec.dt);
  EXPECT_EQ(sum.grains, c.grains);
  EXPECT_EQ(rec.steps_checked, sum.steps);

  // the plane and the walls, at every step
  EXPECT_EQ(rec.off_plane, 0) << rec.off_plane << " grain-steps off the plane y = 0; first: " << rec.first_off_plane;
  EXPECT_EQ(rec.outside, 0) << rec.outside << " grain-steps outside the walls; first: " << rec.first_outside;

  // positive flow; the driver's summary is the counters' count
  ASSERT_FALSE(rec.crossed.empty());
  EXPECT_EQ(sum.crossed, rec.crossed.back());
  EXPECT_GT(sum.flow_rate_grains, 0.0);
  EXPECT_NEAR(sum.flow_rate_grains, rec.crossed.back() / sum.discharge_time, 1e-9 * sum.flow_rate_grains);

  // steady: block flow rates after the transient, compared between halves
  const double t_skip = 0.1 * c.discharge_time, block = 0.02;
  const int blocks = static_cast<int>((c.discharge_time - t_skip) / block + 1e-9);
  ASSERT_GE(blocks, 6) << "discharge too short for the steadiness check";
  std::vector<double> rate(blocks);
  for (int b = 0; b < blocks; ++b) rate[b] = crossed_between(rec, t_skip + b * block, t_skip + (b + 1) * block) / block;
  const int h = blocks / 2;
  auto mean_and_se = [](const std::vector<double>& v) {
    const double m = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
    double s2 = 0.0;
    for (double x : v) s2 += (x - m) * (x - m);
    return std::pair<double, double>{m, std::sqrt(s2 / (v.size() - 1) / v.size())};
  };
  const auto [W1, se1] = mean_and_se(std::vector<double>(rate.begin(), rate.begin() + h));
  const auto [W2, se2] = mean_and_se(std::vector<double>(rate.end() - h, rate.end()));
  std::ostringstream blocks_text;
  for (double w : rate) blocks_text << " " << w;
  EXPECT_GT(W1, 0.0) << "no flow in the first half; block rates [grains/s]:" << blocks_text.str();
  EXPECT_GT(W2, 0.0) << "no flow in the second half; block rates [grains/s]:" << blocks_text.str();
  // the standard error is floored at the Poisson one, sqrt(N)/T, in case the
  // few blocks happen to scatter less than that
  const double se = std::max(std::hypot(se1, se2), std::sqrt((W1 + W2) / (h * block)));
  EXPECT_LT(std::fabs(W1 - W2), 3.0 * se) << "flow rate " << W1 << " then " << W2 << " grains/s (3 se = " << 3.0 * se
                                          << "); block rates:" << blocks_text.str();

  // re-insertion keeps the silo filled
  EXPECT_GT(rec.reinserted, 0) << "no grain was re-inserted";
  EXPECT_GE(rec.left, rec.reinserted);
  EXPECT_LE(rec.left - rec.reinserted, rec.reinsert_failed);
  EXPECT_GE(rec.min_in_silo, 0.9 * rec.filled) << "the silo emptied: " << rec.min_in_silo << " of " << rec.filled;
  EXPECT_LE(rec.max_in_silo, rec.filled);
}

}  // namespace
