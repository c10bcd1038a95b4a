// A run whose first snapshots carry no radii and later ones do (d/2 each): the
// packing fraction must be what it is when no snapshot carries radii.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "siloflow/collector/accumulator.hpp"

namespace siloflow::collector {
namespace {

proto::Snapshot grains(int n, std::uint64_t seed, bool with_radius) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  proto::Snapshot s;
  for (int i = 0; i < n; ++i) {
    s.id.push_back(i);
    s.x.push_back(0.01 * (2 * u(rng) - 1));
    s.y.push_back(0);
    s.z.push_back(0.02 * u(rng));
    s.vx.push_back(0);
    s.vy.push_back(0);
    s.vz.push_back(-0.1 * u(rng));
    if (with_radius) s.radius.push_back(0.5e-3);
  }
  s.header.count = static_cast<std::uint64_t>(n);
  return s;
}

TEST(AccumulatorMixedRadii, LaterRadiiOfHalfDGiveTheSamePacking) {
  proto::RunInfo info;
  info.dim = 2;
  info.d = 1e-3;
  info.aperture_radius = 3e-3;
  info.silo_radius = 1e-2;
  info.snapshot_interval = 0.01;
  BinningSpec b;
  b.transient_time = 0;
  RunAccumulator plain(b, info), mixed(b, info);
  for (int k = 0; k < 12; ++k) {
    const proto::Snapshot s = grains(400, 100 + k, false), r = grains(400, 100 + k, k >= 5);
    proto::SnapshotHeader h = s.header;
    h.discharge_time = 0.01 * (k + 1);
    plain.add(static_cast<std::uint64_t>(k + 1), h, proto::arrays_of(s));
    mixed.add(static_cast<std::uint64_t>(k + 1), h, proto::arrays_of(r));
  }
  const proto::Fields a = plain.fields(), m = mixed.fields();
  ASSERT_EQ(a.packing_mean.size(), m.packing_mean.size());
  int compared = 0;
  for (std::size_t i = 0; i < a.packing_mean.size(); ++i) {
    if (std::isnan(a.packing_mean[i])) continue;
    EXPECT_NEAR(m.packing_mean[i], a.packing_mean[i], 1e-12 * std::max(1.0, a.packing_mean[i])) << "bin " << i;
    EXPECT_NEAR(m.flux_mean[i], a.flux_mean[i], 1e-12 * std::max(1.0, std::fabs(a.flux_mean[i]))) << "bin " << i;
    compared += a.packing_mean[i] > 0;
  }
  EXPECT_GT(compared, 100);
}

}  // namespace
}  // namespace siloflow::collector
