// The accumulator's parts: batch means, the transient detector, the smooth
// kernels' effective volumes (against closed forms), and the bin axis lookup.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "siloflow/collector/batch_means.hpp"
#include "siloflow/collector/grid_rz.hpp"
#include "siloflow/collector/kernel.hpp"
#include "siloflow/collector/transient.hpp"

namespace siloflow::collector {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(BatchMeansStore, MergesPairsWeightedByCountAndDoubles) {
  BatchMeans bm(2, 2);  // K = 2: merge when 4 batches are complete
  // series 0 gets a value every snapshot, series 1 only in snapshots 0, 1, 2
  const double v0[] = {1, 2, 3, 4, 5, 6};
  for (int k = 0; k < 4; ++k) {
    bm.add(0, v0[k]);
    if (k < 3) bm.add(1, 10.0 * (k + 1));
    bm.end_snapshot();
  }
  // 4 batches of 1 merged into 2 batches of 2
  ASSERT_EQ(bm.batches(), 2);
  ASSERT_EQ(bm.batch_size(), 2);
  EXPECT_DOUBLE_EQ(bm.batch_mean(0, 0), 1.5);
  EXPECT_DOUBLE_EQ(bm.batch_mean(1, 0), 3.5);
  EXPECT_EQ(bm.batch_n(1, 1), 1);  // snapshot 3 had no value for series 1
  EXPECT_DOUBLE_EQ(bm.batch_mean(1, 1), 30.0);
  EXPECT_DOUBLE_EQ(bm.batch_mean(0, 1), 15.0);
  // sd of {1.5, 3.5} / sqrt 2 = sqrt(2) / sqrt(2)
  EXPECT_DOUBLE_EQ(bm.sem(0), 1.0);
  EXPECT_NEAR(bm.sem(1), std::sqrt(112.5) / std::sqrt(2.0), 1e-12);
  bm.add(0, 5);
  bm.end_snapshot();  // an open batch does not count
  EXPECT_EQ(bm.batches(), 2);
  bm.add(0, 6);
  bm.end_snapshot();
  EXPECT_EQ(bm.batches(), 3);
  EXPECT_DOUBLE_EQ(bm.batch_mean(2, 0), 5.5);
  EXPECT_TRUE(std::isnan(bm.sem(1)) == false);
  BatchMeans one(1, 4);
  one.add(0, 1);
  one.end_snapshot();
  EXPECT_TRUE(std::isnan(one.sem(0)));  // fewer than 2 batches
}

// A series correlated over tau_int = (1 + phi)/(1 - phi) = 99 snapshots (AR(1), phi = 0.98), 1,600
// snapshots long: batches of one snapshot, doubled to 64 by the end, are shorter than the correlation
// and give errors about sqrt(0.45) of the true one (the variance of a batch mean of an AR(1) series is
// sigma^2/b [tau_int - 2 phi (1 - phi^b) / (b (1 - phi)^2)]); batches that start 400 snapshots long
// (BinningSpec::min_batch_time) give it within the estimator's noise. Over 300 replicas.
TEST(BatchMeansStore, FirstBatchLongerThanTheCorrelationTimeGivesTheTrueError) {
  constexpr double phi = 0.98;
  constexpr int n = 1600, replicas = 300;
  auto ratio = [&](std::int64_t first) {
    std::mt19937_64 rng(7);
    std::normal_distribution<double> eps(0.0, 1.0);
    double mean_sq_sem = 0, m = 0, m2 = 0;
    for (int k = 0; k < replicas; ++k) {
      BatchMeans bm(1, 16, false, first);
      double x = eps(rng) / std::sqrt(1 - phi * phi);  // stationary start
      for (int t = 0; t < n; ++t) {
        x = phi * x + eps(rng);
        bm.add(0, x);
        bm.end_snapshot();
      }
      const auto s = bm.summary(0);
      mean_sq_sem += s.sem * s.sem / replicas;
      const double mean = s.sum / static_cast<double>(s.n);
      m += mean / replicas;
      m2 += mean * mean / replicas;
    }
    const double true_var = (m2 - m * m) * replicas / (replicas - 1);
    return mean_sq_sem / true_var;
  };
  const double short_batches = ratio(1), long_batches = ratio(400);
  EXPECT_LT(short_batches, 0.6);
  EXPECT_GT(long_batches, 0.75);
  EXPECT_LT(long_batches, 1.25);
  BatchMeans b(1, 16, false, 400);
  EXPECT_EQ(b.batch_size(), 400);
  EXPECT_THROW(BatchMeans(1, 16, false, 0), std::invalid_argument);
}

TEST(TransientDetector, NeedsTwoWindowsAndNonZeroFlow) {
  TransientDetector t(3);
  for (int k = 0; k < 10; ++k) EXPECT_FALSE(t.add(0));   // no flow yet
  for (int k = 0; k < 5; ++k) EXPECT_FALSE(t.add(100));  // N1 = 0 + 100s in N2: far apart
  EXPECT_TRUE(t.add(100));                               // windows (100,100,100) vs (100,100,100)
  EXPECT_TRUE(t.done());
  EXPECT_FALSE(t.add(100));  // only once
}

TEST(TransientDetector, PoissonCriterionAtItsBoundary) {
  // N1 = 50, N2 = 50 + 20 = 70: |N1 - N2| = 20 <= 2 sqrt(120) = 21.9 -> ends
  TransientDetector a(2);
  a.add(25);
  a.add(25);
  a.add(35);
  EXPECT_TRUE(a.add(35));
  // N1 = 50, N2 = 74: 24 > 2 sqrt(124) = 22.3 -> not yet
  TransientDetector b(2);
  b.add(25);
  b.add(25);
  b.add(37);
  EXPECT_FALSE(b.add(37));
}

TEST(TransientDetector, RampThenPlateau) {
  const int w = 5;
  TransientDetector t(w);
  std::mt19937_64 rng(7);
  std::poisson_distribution<int> plateau(400);
  int ended = -1;
  for (int k = 1; k <= 200 && ended < 0; ++k) {
    const int c = k <= 30 ? 0 : k <= 70 ? 10 * (k - 30) : plateau(rng);
    if (t.add(c)) ended = k;
  }
  EXPECT_GT(ended, 70);
  EXPECT_LE(ended, 70 + 2 * w + 5);
}

// Closed forms: Lucy (1 + 3q)(1 - q)^3 has integral over the disk pi c^2 / 5 and
// over the ball 16 pi c^3 / 105; far from the axis V_eff = 2 pi r_c (disk) in 3D
// and 2 (disk) in 2D.
TEST(KernelEffectiveVolume, LucyClosedForms) {
  const double c = 1.3e-3;
  const SmoothKernel k(KernelKind::lucy, c);
  const double disk = kPi * c * c / 5, ball = 16 * kPi * c * c * c / 105;
  EXPECT_NEAR(effective_volume(k, 0.0, 3), ball, 1e-7 * ball);
  EXPECT_NEAR(effective_volume(k, 0.0, 2), 2 * disk / 2, 1e-7 * disk);  // half disk x 2 sides
  for (double rc : {c, 2.5 * c, 10 * c}) {
    EXPECT_NEAR(effective_volume(k, rc, 3), 2 * kPi * rc * disk, 1e-7 * 2 * kPi * rc * disk) << rc;
    EXPECT_NEAR(effective_volume(k, rc, 2), 2 * disk, 1e-7 * disk) << rc;
  }
}

TEST(KernelEffectiveVolume, GaussianClosedFormsAndNearAxis) {
  const double s = 0.7e-3;
  const SmoothKernel k(KernelKind::gaussian, s);
  EXPECT_DOUBLE_EQ(k.support, 3 * s);
  const double disk = 2 * kPi * s * s * (1 - std::exp(-4.5));
  const double ball = 4 * kPi * s * s * s * (std::sqrt(kPi / 2) * std::erf(3 / std::sqrt(2.0)) - 3 * std::exp(-4.5));
  EXPECT_NEAR(effective_volume(k, 0.0, 3), ball, 1e-6 * ball);
  EXPECT_NEAR(effective_volume(k, 0.0, 2), disk, 1e-6 * disk);
  EXPECT_NEAR(effective_volume(k, 5 * s, 3), 2 * kPi * 5 * s * disk, 1e-6 * 2 * kPi * 5 * s * disk);
  // between: by a direct quadrature in (r, z), r >= 0
  for (double rc : {0.4 * s, 1.5 * s, 2.9 * s}) {
    for (int dim : {2, 3}) {
      const int n = 800;
      const double S = 3 * s, r0 = std::max(0.0, rc - S), h = (rc + S - r0) / n, hz = 2 * S / n;
      double v = 0;
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          const double r = r0 + (i + 0.5) * h, z = -S + (j + 0.5) * hz;
          v += k.phi2((r - rc) * (r - rc) + z * z) * (dim == 3 ? 2 * kPi * r : 2.0);
        }
      v *= h * hz;
      EXPECT_NEAR(effective_volume(k, rc, dim), v, 2e-3 * v) << rc << " " << dim;
    }
  }
}

TEST(KernelPhi, ShapesAndSupport) {
  const SmoothKernel l(KernelKind::lucy, 2.0), g(KernelKind::gaussian, 1.0);
  EXPECT_DOUBLE_EQ(l.phi2(0), 1.0);
  EXPECT_DOUBLE_EQ(l.phi2(4.0), 0.0);
  EXPECT_NEAR(l.phi2(1.0), (1 + 1.5) * 0.125, 1e-15);  // q = 1/2
  EXPECT_NEAR(g.phi2(1.0), std::exp(-0.5), 1e-15);
  EXPECT_GT(g.phi2(8.99), 0.0);
  EXPECT_DOUBLE_EQ(g.phi2(9.0), 0.0);
  EXPECT_THROW(kernel_kind("tophat"), std::invalid_argument);
}

// The axis lookup against a direct scan of the windows, including points on edges.
TEST(BinningAxis, CellsMatchADirectScanOfTheWindows) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  struct P {
    double origin, s, half;
    int n;
  };
  for (const P& p : {P{0, 0.5e-3, 0.5e-3, 40}, P{-1e-3, 0.3e-3, 0.35e-3, 30}, P{0.2e-3, 0.5e-3, 0.15e-3, 20},
                     P{0, 0.1e-3, 1.7e-3, 60}}) {
    const BinAxis ax(p.origin, p.s, p.n, p.half);
    // cells are in windows: every window's cell range, and the cell of a point,
    // give the same membership as a direct scan
    for (int q = 0; q < 20000; ++q) {
      double x;
      const int i = static_cast<int>(u(rng) * p.n);
      const double pick = u(rng);
      if (pick < 0.3)
        x = ax.lo(i);
      else if (pick < 0.6)
        x = ax.hi(i);
      else
        x = p.origin - 3 * p.half + (p.n * p.s + 6 * p.half) * u(rng);
      const int c = ax.cell(x);
      bool any = false;
      for (int b = 0; b < p.n; ++b) {
        const bool in = ax.lo(b) <= x && x < ax.hi(b);
        any |= in;
        const bool via_cell = c >= 0 && ax.cell_begin(b) <= c && c < ax.cell_end(b);
        ASSERT_EQ(in, via_cell) << "x " << x << " window " << b;
      }
      ASSERT_EQ(any, c >= 0);
    }
  }
}

}  // namespace
}  // namespace siloflow::collector
