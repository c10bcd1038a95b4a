// RunAccumulator: bins against a literal brute-force application of the bin
// definition, known synthetic fields, batch-means errors against an offline
// computation and against known noise, flow rate, transient and gaps.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

#include "accum_test_support.hpp"
#include "siloflow/collector/accumulator.hpp"

namespace siloflow::collector {
namespace {

using testing::header;
using testing::Snap;
constexpr double kPi = std::numbers::pi;
constexpr double d = 1e-3;

proto::RunInfo run_info(int dim, double H_d, double R_d, double interval = 0.01) {
  proto::RunInfo r;
  r.run_id = "test-run";
  r.dim = dim;
  r.d = d;
  r.silo_radius = H_d * d;
  r.aperture_radius = R_d * d;
  r.density = 2500;
  r.snapshot_interval = interval;
  return r;
}

// ---------------------------------------------------------------- grid

TEST(BinningGrid, PaperDefaults3D) {
  BinningSpec sp;
  RunAccumulator acc(sp, run_info(3, 60, 10));
  const proto::Fields f = acc.fields();
  ASSERT_EQ(f.r.size(), 121u);  // 0, 0.5 d, ..., 60 d
  ASSERT_EQ(f.z.size(), 81u);   // 0 .. 4 R = 40 d
  EXPECT_NEAR(f.r.back(), 60 * d, 1e-12);
  EXPECT_NEAR(f.z.back(), 40 * d, 1e-12);
  EXPECT_NEAR(f.r[3], 1.5 * d, 1e-15);
  EXPECT_DOUBLE_EQ(f.r_half, 0.5 * d);
  EXPECT_DOUBLE_EQ(f.z_half, 0.5 * d);  // dh = d in 3D
  EXPECT_EQ(f.kernel, "box");
  EXPECT_EQ(f.dim, 3);
  EXPECT_EQ(f.run_id, "test-run");
  EXPECT_EQ(f.bins(), f.vz_mean.size());
  EXPECT_EQ(f.snapshots_used, 0);
  EXPECT_TRUE(std::isnan(f.vz_mean[0]));
  EXPECT_TRUE(std::isnan(f.density_mean[0]));
  EXPECT_TRUE(std::isnan(f.W));
}

TEST(BinningGrid, PaperDefaults2DAndSmallAperture) {
  BinningSpec sp;
  RunAccumulator acc(sp, run_info(2, 100, 2));
  const proto::Fields f = acc.fields();
  EXPECT_EQ(f.r.size(), 201u);
  EXPECT_EQ(f.z.size(), 21u);            // z_max = max(4 R, 10 d) = 10 d
  EXPECT_DOUBLE_EQ(f.z_half, 0.75 * d);  // dh = 1.5 d in 2D
  BinningSpec sp2;
  sp2.z_min_d = -2;
  sp2.z_max_d = 3;
  sp2.r_max_d = 4;
  sp2.z_window_d = 2;
  const proto::Fields g = RunAccumulator(sp2, run_info(2, 100, 2)).fields();
  EXPECT_EQ(g.r.size(), 9u);
  ASSERT_EQ(g.z.size(), 11u);
  EXPECT_NEAR(g.z.front(), -2 * d, 1e-15);
  EXPECT_DOUBLE_EQ(g.z_half, d);
}

TEST(BinningGrid, BadRunInfoIsRejected) {
  BinningSpec sp;
  EXPECT_THROW(RunAccumulator(sp, run_info(3, 0, 5)), std::invalid_argument);  // no silo radius, no r_max_d
  EXPECT_THROW(RunAccumulator(sp, run_info(4, 60, 5)), std::invalid_argument);
  sp.spacing_d = -1;
  EXPECT_THROW(RunAccumulator(sp, run_info(3, 60, 5)), std::invalid_argument);
}

TEST(BinningGrid, MismatchedArraysAreRejected) {
  BinningSpec sp;
  sp.transient_time = 0;
  RunAccumulator acc(sp, run_info(3, 10, 2));
  Snap s;
  s.push(0, 0, d, -1);
  s.x.push_back(0);  // x longer than z
  EXPECT_THROW(acc.add(1, header(0.01), s.arrays()), std::invalid_argument);
}

// ---------------------------------------------------------------- brute force

struct Cfg {
  int dim;
  double spacing, rwin, zwin, rmax_d, zmin_d, zmax_d;
  double H_d, R_d;
  bool radius;
};

double ref_volume(int dim, double rc, double hr, double hz) {
  const double ro = rc + hr, ri = std::max(rc - hr, 0.0);
  return dim == 3 ? kPi * (ro * ro - ri * ri) * 2 * hz : 2 * (ro - ri) * 2 * hz;
}

// Applies the bin definition literally: every bin against every grain.
void check_against_brute_force(const Cfg& c, std::uint64_t seed) {
  BinningSpec sp;
  sp.spacing_d = c.spacing;
  sp.r_window_d = c.rwin;
  sp.z_window_d = c.zwin;
  sp.r_max_d = c.rmax_d;
  sp.z_min_d = c.zmin_d;
  sp.z_max_d = c.zmax_d;
  sp.transient_time = 0;
  const proto::RunInfo ri = run_info(c.dim, c.H_d, c.R_d, 0.01);
  RunAccumulator acc(sp, ri);
  const proto::Fields g = acc.fields();
  const std::size_t nr = g.r.size(), nz = g.z.size(), nb = nr * nz;
  // the grid itself, from the spec's formulas
  const double s = c.spacing * d;
  for (std::size_t i = 0; i < nr; ++i) ASSERT_NEAR(g.r[i], i * s, 1e-15);
  for (std::size_t k = 0; k < nz; ++k) ASSERT_NEAR(g.z[k], c.zmin_d * d + k * s, 1e-15);
  ASSERT_DOUBLE_EQ(g.r_half, c.rwin * d / 2);
  ASSERT_DOUBLE_EQ(g.z_half, (c.zwin > 0 ? c.zwin : (c.dim == 3 ? 1.0 : 1.5)) * d / 2);
  const double rmax = (c.rmax_d > 0 ? c.rmax_d : c.H_d) * d;
  ASSERT_LE(g.r.back(), rmax * (1 + 1e-12));
  ASSERT_GT(g.r.back() + s, rmax * (1 + 1e-12));

  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const double hr = g.r_half, hz = g.z_half, rho = ri.density;
  const double r_hi = g.r.back() + 2 * d, z_lo = g.z.front() - 2 * d, z_hi = g.z.back() + 2 * d;

  std::vector<double> sum_vz(nb, 0), sum_den(nb, 0), sum_flux(nb, 0), sum_absflux(nb, 0), sum_pack(nb, 0);
  std::vector<std::int64_t> cnt(nb, 0), with(nb, 0);
  std::int64_t outside = 0;
  const int snaps = 3;
  for (int t = 0; t < snaps; ++t) {
    Snap sn;
    auto put = [&](double rr, double zz, bool on_axis_x) {
      double x, y;
      if (c.dim == 2) {
        x = u(rng) < 0.5 ? -rr : rr;
        y = 0;
      } else if (on_axis_x) {  // exact r' = |x|
        x = u(rng) < 0.5 ? -rr : rr;
        y = 0;
      } else {
        const double th = 2 * kPi * u(rng);
        x = rr * std::cos(th);
        y = rr * std::sin(th);
      }
      const double v = -2 + 2.5 * u(rng);
      if (c.radius)
        sn.push(x, y, zz, v, d / 2 * (0.8 + 0.4 * u(rng)));
      else
        sn.push(x, y, zz, v);
    };
    for (int k = 0; k < 3000; ++k) put(r_hi * u(rng), z_lo + (z_hi - z_lo) * u(rng), false);
    // on the windows' edges and centres, exactly
    for (int k = 0; k < 400; ++k) {
      const std::size_t i = std::min<std::size_t>(nr - 1, static_cast<std::size_t>(u(rng) * nr));
      const std::size_t l = std::min<std::size_t>(nz - 1, static_cast<std::size_t>(u(rng) * nz));
      const int cr = static_cast<int>(u(rng) * 3), cz = static_cast<int>(u(rng) * 3);
      double rr = cr == 0 ? g.r[i] + hr : cr == 1 ? g.r[i] - hr : g.r[i];
      if (rr < 0) rr = 0;
      const double zz = cz == 0 ? g.z[l] - hz : cz == 1 ? g.z[l] + hz : g.z[l];
      put(rr, zz, true);
    }
    put(0.5 * d, std::numeric_limits<double>::quiet_NaN(), true);  // a NaN position is in no bin
    ASSERT_EQ(sn.size(), 3401u);

    acc.add(static_cast<std::uint64_t>(t + 1), header(0.01 * (t + 1)), sn.arrays());

    std::vector<double> rp(sn.size());
    for (std::size_t q = 0; q < sn.size(); ++q)
      rp[q] = c.dim == 3 ? std::sqrt(sn.x[q] * sn.x[q] + sn.y[q] * sn.y[q]) : std::fabs(sn.x[q]);
    std::vector<char> in_any(sn.size(), 0);
    for (std::size_t l = 0; l < nz; ++l)
      for (std::size_t i = 0; i < nr; ++i) {
        const std::size_t b = l * nr + i;
        std::int64_t n = 0;
        double svz = 0, smv = 0, sabs = 0, svol = 0;
        for (std::size_t q = 0; q < sn.size(); ++q) {
          if (g.r[i] - hr <= rp[q] && rp[q] < g.r[i] + hr && g.z[l] - hz <= sn.z[q] && sn.z[q] < g.z[l] + hz) {
            const double rad = c.radius ? sn.radius[q] : d / 2;
            const double m = rho * kPi / 6 * std::pow(2 * rad, 3);
            ++n;
            svz += sn.vz[q];
            smv += m * sn.vz[q];
            sabs += m * std::fabs(sn.vz[q]);
            svol += c.dim == 3 ? 4.0 / 3.0 * kPi * std::pow(rad, 3) : kPi * rad * rad;
            in_any[q] = 1;
          }
        }
        const double V = ref_volume(c.dim, g.r[i], hr, hz);
        cnt[b] += n;
        if (n > 0) {
          ++with[b];
          sum_vz[b] += svz / n;
        }
        sum_den[b] += n / V;
        sum_flux[b] += smv / V;
        sum_absflux[b] += sabs / V;
        sum_pack[b] += svol / V;
      }
    for (char a : in_any) outside += a ? 0 : 1;
  }

  const proto::Fields f = acc.fields();
  ASSERT_EQ(f.bins(), nb);
  EXPECT_EQ(f.snapshots_used, snaps);
  EXPECT_EQ(f.outside, outside);
  int bins_with_data = 0;
  for (std::size_t b = 0; b < nb; ++b) {
    SCOPED_TRACE(::testing::Message() << "bin " << b << " (ir " << b % nr << ", iz " << b / nr << ")");
    ASSERT_EQ(f.count[b], cnt[b]);
    ASSERT_EQ(f.snapshots_with_data[b], with[b]);
    if (with[b] > 0) {
      ++bins_with_data;
      const double ref = sum_vz[b] / with[b];
      ASSERT_NEAR(f.vz_mean[b], ref, 1e-12 * std::max(1.0, std::fabs(ref)));
    } else {
      ASSERT_TRUE(std::isnan(f.vz_mean[b]));
    }
    const double den = sum_den[b] / snaps, flux = sum_flux[b] / snaps, pack = sum_pack[b] / snaps;
    ASSERT_NEAR(f.density_mean[b], den, 1e-12 * den + 1e-300);
    ASSERT_NEAR(f.flux_mean[b], flux, 1e-12 * sum_absflux[b] / snaps + 1e-300);
    ASSERT_NEAR(f.packing_mean[b], pack, 1e-12 * pack + 1e-300);
  }
  EXPECT_GT(bins_with_data, static_cast<int>(nb) / 2);
  EXPECT_GT(outside, 3);  // the test does exercise the outside count
}

TEST(BinningBruteForce, Paper3D) { check_against_brute_force({3, 0.5, 1.0, 0.0, 0.0, -1.0, 0.0, 6, 1.5, false}, 1); }
TEST(BinningBruteForce, Paper2DWithRadii) {
  check_against_brute_force({2, 0.5, 1.0, 0.0, 0.0, 0.0, 8.0, 5, 2, true}, 2);
}
TEST(BinningBruteForce, OddWindows3DWithRadii) {
  check_against_brute_force({3, 0.3, 0.7, 1.1, 4.1, 0.2, 5.0, 60, 5, true}, 3);
}
TEST(BinningBruteForce, GapsBetweenWindows2D) {
  check_against_brute_force({2, 0.5, 0.4, 0.3, 4.0, -0.5, 4.0, 60, 5, false}, 4);
}
TEST(BinningBruteForce, WideOverlap3D) {
  check_against_brute_force({3, 0.35, 2.5, 3.1, 5.0, 0.0, 6.0, 60, 5, false}, 5);
}

// ---------------------------------------------------------------- known field

// Grains uniform in a cylinder r < Rg, 0 <= z < Lz (3D).
struct Field3D {
  double A = 0.4, Rr = 7 * d, L = 10 * d;
  double vz(double r, double z, bool radial = true) const {
    return -A * (radial ? 1 - (r / Rr) * (r / Rr) : 1.0) * (1 + z / L);
  }
};

Snap uniform_cylinder(std::mt19937_64& rng, int n, double Rg, double Lz, const Field3D& fld, bool radial) {
  std::uniform_real_distribution<double> u(0, 1);
  Snap s;
  for (int k = 0; k < n; ++k) {
    const double r = Rg * std::sqrt(u(rng)), th = 2 * kPi * u(rng), z = Lz * u(rng);
    s.push(r * std::cos(th), r * std::sin(th), z, fld.vz(r, z, radial));
  }
  return s;
}

TEST(AccumKnownField, BoxMeansAndDensityMatchTheAnalyticBinAverages) {
  const double Rg = 8 * d, Lz = 12 * d;
  const int N = 20000, S = 40;
  const double n0 = N / (kPi * Rg * Rg * Lz);
  BinningSpec sp;
  sp.r_max_d = 6;
  sp.z_min_d = 1;
  sp.z_max_d = 11;
  sp.transient_time = 0;
  RunAccumulator acc(sp, run_info(3, 60, 5));
  Field3D fld;
  std::mt19937_64 rng(11);
  for (int t = 1; t <= S; ++t) acc.add(t, header(0.01 * t), uniform_cylinder(rng, N, Rg, Lz, fld, true).arrays());
  const proto::Fields f = acc.fields();
  const std::size_t nr = f.r.size();
  double chi2_v = 0, chi2_n = 0;
  int m = 0;
  for (std::size_t b = 0; b < f.bins(); ++b) {
    const double rc = f.r[b % nr], zc = f.z[b / nr], hr = f.r_half, hz = f.z_half;
    const double ri = std::max(rc - hr, 0.0), ro = rc + hr;
    // <r^2>, <r^4> over the annulus with weight r dr; <z> = zc, <z^2> = zc^2 + hz^2/3
    const double r2 = (ro * ro + ri * ri) / 2;
    const double r4 = (std::pow(ro, 6) - std::pow(ri, 6)) / 3 / (ro * ro - ri * ri);
    const double Rr2 = fld.Rr * fld.Rr;
    const double ef = 1 - r2 / Rr2, ef2 = 1 - 2 * r2 / Rr2 + r4 / (Rr2 * Rr2);
    const double eg = 1 + zc / fld.L, eg2 = eg * eg + hz * hz / 3 / (fld.L * fld.L);
    const double mean = -fld.A * ef * eg;
    const double var = fld.A * fld.A * ef2 * eg2 - mean * mean;
    const double V = ref_volume(3, rc, hr, hz);
    // mean of S snapshot means of ~n0 V grains each (1.3: E[1/n] > 1/E[n] for small n)
    const double sig_v = std::sqrt(1.3 * var / (n0 * V * S));
    const double sig_n = std::sqrt(n0 / (V * S));
    ASSERT_GT(f.snapshots_with_data[b], S / 2);
    EXPECT_NEAR(f.vz_mean[b], mean, 5 * sig_v) << "bin " << b;
    EXPECT_NEAR(f.density_mean[b], n0, 5 * sig_n) << "bin " << b;
    EXPECT_NEAR(f.packing_mean[b], n0 * kPi / 6 * d * d * d, 5 * sig_n * kPi / 6 * d * d * d);
    EXPECT_NEAR(f.flux_mean[b], 2500 * kPi / 6 * d * d * d * n0 * mean,
                2500 * kPi / 6 * d * d * d * (n0 * 5 * sig_v + std::fabs(mean) * 5 * sig_n));
    chi2_v += std::pow((f.vz_mean[b] - mean) / sig_v, 2);
    chi2_n += std::pow((f.density_mean[b] - n0) / sig_n, 2);
    ++m;
  }
  // the scatter is statistical (not a bias): mean squared pulls near 1
  EXPECT_LT(chi2_v / m, 1.5);
  EXPECT_LT(chi2_n / m, 1.5);
  EXPECT_GT(chi2_n / m, 0.6);
  // grains outside every window: r' >= 6.5 d or z' outside [0.5 d, 11.5 d)
  const double p_out = 1 - std::pow(6.5 / 8, 2) * (11.0 / 12);
  const double n_all = static_cast<double>(S) * N;
  EXPECT_NEAR(static_cast<double>(f.outside), n_all * p_out, 5 * std::sqrt(n_all * p_out * (1 - p_out)));
}

// V_eff by a plain 2D midpoint quadrature over (r >= 0, z), independent of kernel.cpp.
double quad_veff(const std::string& kernel, double w, double rc, int dim) {
  const double S = kernel == "lucy" ? w : 3 * w;
  auto phi = [&](double q2) {
    if (kernel == "lucy") {
      if (q2 >= w * w) return 0.0;
      const double q = std::sqrt(q2) / w;
      return (1 + 3 * q) * std::pow(1 - q, 3);
    }
    return q2 < 9 * w * w ? std::exp(-0.5 * q2 / (w * w)) : 0.0;
  };
  const int n = 600;
  const double r0 = std::max(0.0, rc - S), r1 = rc + S, hrs = (r1 - r0) / n, hzs = 2 * S / n;
  double v = 0;
  for (int i = 0; i < n; ++i) {
    const double r = r0 + (i + 0.5) * hrs;
    for (int k = 0; k < n; ++k) {
      const double z = -S + (k + 0.5) * hzs;
      v += phi((r - rc) * (r - rc) + z * z) * (dim == 3 ? 2 * kPi * r : 2.0);
    }
  }
  return v * hrs * hzs;
}

void check_smooth_uniform(const std::string& kernel, double width_d, std::uint64_t seed) {
  const double Rg = 8 * d, Lz = 12 * d;
  const int N = 20000, S = 30;
  const double n0 = N / (kPi * Rg * Rg * Lz);
  BinningSpec sp;
  sp.kernel = kernel;
  sp.kernel_width_d = width_d;
  sp.r_max_d = 6;
  sp.z_min_d = 2;
  sp.z_max_d = 10;
  sp.transient_time = 0;
  RunAccumulator acc(sp, run_info(3, 60, 5));
  Field3D fld;
  std::mt19937_64 rng(seed);
  for (int t = 1; t <= S; ++t) acc.add(t, header(0.01 * t), uniform_cylinder(rng, N, Rg, Lz, fld, false).arrays());
  const proto::Fields f = acc.fields();
  EXPECT_EQ(f.kernel, kernel);
  EXPECT_DOUBLE_EQ(f.kernel_width, width_d * d);
  const double sup = (kernel == "lucy" ? 1 : 3) * width_d * d;
  const std::size_t nr = f.r.size();
  std::vector<double> veff(nr);
  for (std::size_t i = 0; i < nr; ++i) veff[i] = quad_veff(kernel, width_d * d, f.r[i], 3);
  double chi2 = 0;
  int m = 0;
  for (std::size_t b = 0; b < f.bins(); ++b) {
    const std::size_t i = b % nr;
    const double rc = f.r[i], zc = f.z[b / nr];
    if (rc + sup > Rg || zc - sup < 0 || zc + sup > Lz) continue;
    // sd of sum(phi) <= sqrt(n0 V_eff) (phi <= 1); of the weighted mean <= spread / sqrt(n0 V_eff)
    const double sig_n = std::sqrt(n0 / (veff[i] * S));
    const double sig_v = fld.A * sup / fld.L / std::sqrt(n0 * veff[i] * S);
    EXPECT_NEAR(f.density_mean[b], n0, 5 * sig_n) << "bin " << b << " r " << rc / d << " z " << zc / d;
    EXPECT_NEAR(f.vz_mean[b], fld.vz(rc, zc, false), 5 * sig_v) << "bin " << b;
    chi2 += std::pow((f.density_mean[b] - n0) / sig_n, 2);
    ++m;
  }
  ASSERT_GT(m, 20);
  EXPECT_LT(chi2 / m, 1.5);  // sig_n is an upper bound: no lower limit
}

TEST(AccumKnownField, LucyReproducesUniformDensityIncludingTheAxis) { check_smooth_uniform("lucy", 1.5, 21); }
TEST(AccumKnownField, GaussianReproducesUniformDensityIncludingTheAxis) { check_smooth_uniform("gaussian", 0.5, 22); }

TEST(AccumKnownField, Box2DDensityIsPerUnitAreaOfThePlane) {
  // quasi-2D: grains uniform in |x| < Xg, 0 <= z < Lz, y = 0
  const double Xg = 6 * d, Lz = 8 * d;
  const int N = 4000, S = 40;
  const double n0 = N / (2 * Xg * Lz);
  BinningSpec sp;
  sp.r_max_d = 5;
  sp.z_min_d = 1;
  sp.z_max_d = 7;
  sp.transient_time = 0;
  RunAccumulator acc(sp, run_info(2, 60, 5));
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> u(0, 1);
  for (int t = 1; t <= S; ++t) {
    Snap s;
    for (int k = 0; k < N; ++k) s.push(Xg * (2 * u(rng) - 1), 0, Lz * u(rng), -1.0);
    acc.add(t, header(0.01 * t), s.arrays());
  }
  const proto::Fields f = acc.fields();
  const std::size_t nr = f.r.size();
  for (std::size_t b = 0; b < f.bins(); ++b) {
    const double V = ref_volume(2, f.r[b % nr], f.r_half, f.z_half);
    EXPECT_NEAR(f.density_mean[b], n0, 5 * std::sqrt(n0 / (V * S))) << "bin " << b;
    EXPECT_NEAR(f.packing_mean[b], n0 * kPi * d * d / 4, 5 * std::sqrt(n0 / (V * S)) * kPi * d * d / 4);
    EXPECT_DOUBLE_EQ(f.vz_mean[b], -1.0);
  }
}

// ---------------------------------------------------------------- errors

// Online SEM equals the batch-means formula computed here from the per-snapshot
// bin means, with the partition the doubling rule implies.
TEST(AccumBatchMeans, SemEqualsOfflineBatchMeansAfterMerges) {
  const int K = 4, S = 100;
  BinningSpec sp;
  sp.batches = K;
  sp.spacing_d = 1;
  sp.r_window_d = 1;
  sp.z_window_d = 1;
  sp.r_max_d = 3;
  sp.z_min_d = 0.5;
  sp.z_max_d = 2.5;
  sp.transient_time = 0;
  const proto::RunInfo ri = run_info(2, 60, 5, 0.01);
  RunAccumulator acc(sp, ri);
  const proto::Fields g = acc.fields();
  const std::size_t nr = g.r.size(), nb = g.bins();
  ASSERT_EQ(nb, 12u);
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> u(0, 1);
  std::poisson_distribution<int> pois(1.2), cross(30);
  // per snapshot: bin mean of v_z (NaN if empty), density, rate
  std::vector<std::vector<double>> vz(S, std::vector<double>(nb)), den(S, std::vector<double>(nb));
  std::vector<double> rate(S);
  double t = 0;
  acc.add(1, header(0.0), Snap{}.arrays());  // t = 0 <= transient_time: starts the clock
  for (int k = 0; k < S; ++k) {
    Snap s;
    for (std::size_t b = 0; b < nb; ++b) {
      const int n = pois(rng);  // often 0: bins without data in some snapshots
      double sum = 0;
      for (int q = 0; q < n; ++q) {
        const double v = -1 + 0.3 * u(rng) + 0.2 * std::sin(0.1 * k);  // correlated in time
        s.push(g.r[b % nr] + 0.4 * d * (2 * u(rng) - 1), 0, g.z[b / nr] + 0.4 * d * (2 * u(rng) - 1), v);
        sum += v;
      }
      vz[k][b] = n > 0 ? sum / n : std::nan("");
      den[k][b] = n / ref_volume(2, g.r[b % nr], g.r_half, g.z_half);
    }
    const double dt = 0.01 * (1 + 0.5 * u(rng));  // irregular intervals
    t += dt;
    const int c = cross(rng);
    rate[k] = c / dt;
    acc.add(k + 2, header(t, c, c * 1e-6), s.arrays());

    // the partition after k+1 snapshots: b = smallest power of two with floor(n/b) < 2K
    const int n = k + 1;
    int bs = 1;
    while (n / bs >= 2 * K) bs *= 2;
    const int B = n / bs;
    const proto::Fields f = acc.fields();
    ASSERT_EQ(f.batch_size, bs) << "after " << n;
    ASSERT_EQ(f.batches, B) << "after " << n;
    auto offline = [&](auto value_of, bool skip_nan) {
      std::vector<double> means;
      for (int j = 0; j < B; ++j) {
        double sum = 0;
        int cnt = 0;
        for (int q = j * bs; q < (j + 1) * bs; ++q) {
          const double x = value_of(q);
          if (skip_nan && std::isnan(x)) continue;
          sum += x;
          ++cnt;
        }
        if (cnt > 0) means.push_back(sum / cnt);
      }
      if (means.size() < 2) return std::nan("");
      double mu = 0;
      for (double x : means) mu += x / means.size();
      double ss = 0;
      for (double x : means) ss += (x - mu) * (x - mu);
      return std::sqrt(ss / (means.size() - 1) / means.size());
    };
    auto same = [](double a, double b) {
      if (std::isnan(b)) return std::isnan(a);
      return std::fabs(a - b) <= 1e-9 * std::fabs(b) + 1e-300;
    };
    for (std::size_t b = 0; b < nb; ++b) {
      // the means: v_z over the snapshots with data, density over all (empty = 0)
      double mv = 0, md = 0;
      int with = 0;
      for (int q = 0; q < n; ++q) {
        md += den[q][b] / n;
        if (!std::isnan(vz[q][b])) mv += vz[q][b], ++with;
      }
      ASSERT_EQ(f.snapshots_with_data[b], with);
      ASSERT_TRUE(same(f.density_mean[b], md)) << "after " << n << " bin " << b;
      ASSERT_TRUE(same(f.vz_mean[b], with > 0 ? mv / with : std::nan(""))) << "after " << n << " bin " << b;
      const double sv = offline([&](int q) { return vz[q][b]; }, true);
      const double sd = offline([&](int q) { return den[q][b]; }, false);
      ASSERT_TRUE(same(f.vz_sem[b], sv)) << "after " << n << " bin " << b << ": " << f.vz_sem[b] << " vs " << sv;
      ASSERT_TRUE(same(f.density_sem[b], sd)) << "after " << n << " bin " << b;
    }
    const double sw = offline([&](int q) { return rate[q]; }, false);
    ASSERT_TRUE(same(f.W_grains_err, sw)) << "after " << n << ": " << f.W_grains_err << " vs " << sw;
    ASSERT_TRUE(same(f.W_err, offline([&](int q) { return rate[q] * 1e-6; }, false))) << "after " << n;
  }
  const proto::Fields f = acc.fields();
  EXPECT_EQ(f.batch_size, 16);  // 100 snapshots, K = 4: 6 batches of 16
  EXPECT_EQ(f.batches, 6);
}

// Independent Gaussian noise per snapshot: SEM ~ sigma/sqrt(n), pulls ~68% within 1 SEM.
TEST(AccumBatchMeans, SemOfIndependentNoiseAndPullCoverage) {
  const double mu = -0.7, sigma = 0.2;
  const int S = 200, seeds = 10;
  BinningSpec sp;
  sp.spacing_d = 1;
  sp.r_window_d = 1;
  sp.z_window_d = 1;
  sp.r_max_d = 9;
  sp.z_min_d = 0;
  sp.z_max_d = 9;
  sp.transient_time = 0;
  int within = 0, total = 0, ratio_ok = 0;
  double ratio_sum = 0;
  for (int sd = 0; sd < seeds; ++sd) {
    RunAccumulator acc(sp, run_info(2, 60, 5));
    const proto::Fields g = acc.fields();
    const std::size_t nr = g.r.size();
    std::mt19937_64 rng(100 + sd);
    std::normal_distribution<double> noise(0, sigma);
    for (int t = 1; t <= S; ++t) {
      Snap s;
      for (std::size_t b = 0; b < g.bins(); ++b)
        s.push(g.r[b % nr] + 0.1 * d, 0, g.z[b / nr] + 0.1 * d, mu + noise(rng));
      acc.add(t, header(0.01 * t), s.arrays());
    }
    const proto::Fields f = acc.fields();
    ASSERT_EQ(f.bins(), 100u);
    for (std::size_t b = 0; b < f.bins(); ++b) {
      ASSERT_EQ(f.count[b], S);
      const double ratio = f.vz_sem[b] / (sigma / std::sqrt(S));
      ASSERT_GT(ratio, 0.4);
      ASSERT_LT(ratio, 1.7);
      ratio_sum += ratio;
      ratio_ok += std::fabs(ratio - 1) < 0.3;
      within += std::fabs(f.vz_mean[b] - mu) < f.vz_sem[b];
      ++total;
    }
  }
  EXPECT_NEAR(ratio_sum / total, 1.0, 0.1);
  EXPECT_GT(ratio_ok, 0.85 * total);
  const double cover = static_cast<double>(within) / total;
  EXPECT_GT(cover, 0.58);
  EXPECT_LT(cover, 0.78);
}

// ---------------------------------------------------------------- flow rate

TEST(AccumFlowRate, WAndItsErrorMatchAKnownPoissonRate) {
  const double dt = 0.01, lambda = 50, m = 2500 * kPi / 6 * d * d * d;
  const int S = 400;
  BinningSpec sp;
  sp.transient_time = 0;  // the snapshot at t = 0 starts the clock
  RunAccumulator acc(sp, run_info(3, 10, 2, dt));
  std::mt19937_64 rng(51);
  std::poisson_distribution<int> pois(lambda);
  Snap empty;
  std::int64_t total = 0;
  for (int k = 0; k <= S; ++k) {
    const int c = k == 0 ? 1000 : pois(rng);  // crossings before t = 0 are not counted
    if (k > 0) total += c;
    acc.add(k + 1, header(k * dt, c, c * m), empty.arrays());
  }
  const proto::Fields f = acc.fields();
  EXPECT_EQ(f.snapshots_used, S);
  EXPECT_EQ(f.crossed, total);
  EXPECT_NEAR(f.averaged_time, S * dt, 1e-9);
  EXPECT_DOUBLE_EQ(f.transient_end, 0.0);
  const double W0 = lambda / dt, err0 = std::sqrt(lambda) / dt / std::sqrt(S);
  EXPECT_NEAR(f.W_grains, W0, 4 * err0);
  EXPECT_NEAR(f.W_grains, total / (S * dt), 1e-9 * W0);
  EXPECT_NEAR(f.W, f.W_grains * m, 1e-9 * f.W);
  EXPECT_NEAR(f.W_grains_err, err0, 0.35 * err0);
  EXPECT_NEAR(f.W_err, f.W_grains_err * m, 1e-9 * f.W_err);
}

TEST(AccumFlowRate, GapUsesTheSnapshotInterval) {
  // seq 4..5 lost: the crossings of snapshot 6 cover one interval, not three
  BinningSpec sp;
  sp.transient_time = 0;
  RunAccumulator acc(sp, run_info(3, 10, 2, 0.1));
  Snap empty;
  const int seqs[] = {1, 2, 3, 6, 7};
  for (int q : seqs) acc.add(q, header(0.1 * (q - 1), 10, 0), empty.arrays());
  const proto::Fields f = acc.fields();
  EXPECT_EQ(f.gaps, 2);
  EXPECT_EQ(f.snapshots_used, 4);
  EXPECT_NEAR(f.averaged_time, 0.4, 1e-12);
  EXPECT_NEAR(f.W_grains, 100, 1e-9);
}

// ---------------------------------------------------------------- transient

TEST(AccumTransient, ConfiguredTimeExcludesEarlySnapshots) {
  BinningSpec sp;
  sp.transient_time = 0.5;
  RunAccumulator acc(sp, run_info(3, 10, 2, 0.1));
  for (int k = 1; k <= 20; ++k) {
    const double t = 0.1 * k;
    Snap s;
    s.push(0.2 * d, 0, 2 * d, t <= 0.5 + 1e-12 ? 5.0 : -1.0);
    acc.add(k, header(t, t <= 0.5 + 1e-12 ? 1000 : 7, 0), s.arrays());
    const proto::Fields f = acc.fields();
    if (t < 0.55) {
      EXPECT_FALSE(f.transient_done) << t;
      EXPECT_EQ(f.snapshots_used, 0);
      EXPECT_TRUE(std::isnan(f.vz_mean[4 * f.r.size()]));
    }
  }
  const proto::Fields f = acc.fields();
  EXPECT_TRUE(f.transient_done);
  EXPECT_FALSE(f.transient_auto);
  EXPECT_NEAR(f.transient_end, 0.5, 1e-12);
  EXPECT_EQ(f.snapshots_total, 20);
  EXPECT_EQ(f.snapshots_used, 15);
  EXPECT_EQ(f.crossed, 15 * 7);
  EXPECT_NEAR(f.averaged_time, 1.5, 1e-9);
  const std::size_t b = 4 * f.r.size();  // r = 0, z = 2 d
  EXPECT_NEAR(f.z[4], 2 * d, 1e-15);
  EXPECT_EQ(f.vz_mean[b], -1.0);
  EXPECT_EQ(f.count[b], 15);
}

TEST(AccumTransient, EndTimeLeavesOutLaterSnapshotsSoTwoWindowsSplitTheRun) {
  // velocity -1 up to t = 1.0, then -3; crossings 7 per snapshot, then 11
  auto feed = [](RunAccumulator& acc) {
    for (int k = 1; k <= 20; ++k) {
      const double t = 0.1 * k;
      const bool early = t <= 1.0 + 1e-12;
      Snap s;
      s.push(0.2 * d, 0, 2 * d, early ? -1.0 : -3.0);
      acc.add(k, header(t, early ? 7 : 11, 0), s.arrays());
    }
  };
  BinningSpec first;
  first.transient_time = 0.3 + 1e-9;
  first.end_time = 1.0 + 1e-9;
  RunAccumulator a(first, run_info(3, 10, 2, 0.1));
  feed(a);
  BinningSpec second;
  second.transient_time = 1.0 + 1e-9;
  RunAccumulator c(second, run_info(3, 10, 2, 0.1));
  feed(c);
  const proto::Fields fa = a.fields(), fc = c.fields();
  const std::size_t bin = 4 * fa.r.size();  // r = 0, z = 2 d
  EXPECT_EQ(fa.snapshots_total, 20);
  EXPECT_EQ(fa.snapshots_used, 7);  // t = 0.4 ... 1.0
  EXPECT_EQ(fa.vz_mean[bin], -1.0);
  EXPECT_EQ(fa.count[bin], 7);
  EXPECT_NEAR(fa.averaged_time, 0.7, 1e-9);
  EXPECT_NEAR(fa.W_grains, 70.0, 1e-9);
  EXPECT_EQ(fc.snapshots_used, 10);  // t = 1.1 ... 2.0
  EXPECT_EQ(fc.vz_mean[bin], -3.0);
  EXPECT_NEAR(fc.W_grains, 110.0, 1e-9);
  BinningSpec bad;
  bad.transient_time = 0.5;
  bad.end_time = 0.4;
  EXPECT_THROW(validate(bad), std::invalid_argument);
  bad.end_time = -1;
  EXPECT_THROW(validate(bad), std::invalid_argument);
}

TEST(AccumBatchMeans, MinBatchTimeSetsTheFirstBatchInSnapshotsOfTheRunsInterval) {
  BinningSpec sp;
  sp.transient_time = 0;
  sp.min_batch_time = 0.35;  // 3.5 intervals of 0.1 s: batches of 4 snapshots
  RunAccumulator acc(sp, run_info(3, 10, 2, 0.1));
  Snap s;
  s.push(0.2 * d, 0, 2 * d, -1.0);
  for (int k = 1; k <= 21; ++k) acc.add(k, header(0.1 * k, 5, 0), s.arrays());
  const proto::Fields f = acc.fields();
  EXPECT_EQ(f.batch_size, 4);
  EXPECT_EQ(f.batches, 5);                              // 20 snapshots in complete batches, the 21st in the open one
  RunAccumulator unknown(sp, run_info(3, 10, 2, 0.0));  // no interval: batches of one snapshot
  for (int k = 1; k <= 3; ++k) unknown.add(k, header(0.1 * k, 5, 0), s.arrays());
  EXPECT_EQ(unknown.fields().batch_size, 1);
}

TEST(AccumTransient, ExplicitZeroUsesTheSnapshotIntervalOrSkipsTheFirst) {
  BinningSpec sp;
  sp.transient_time = 0;
  Snap empty;
  {
    RunAccumulator acc(sp, run_info(3, 10, 2, 0.1));
    for (int k = 1; k <= 5; ++k) acc.add(k, header(0.1 * k, 3, 0), empty.arrays());
    const proto::Fields f = acc.fields();
    EXPECT_EQ(f.snapshots_used, 5);
    EXPECT_NEAR(f.averaged_time, 0.5, 1e-12);
    EXPECT_NEAR(f.transient_end, 0.0, 1e-12);
  }
  {
    RunAccumulator acc(sp, run_info(3, 10, 2, 0.0));  // interval unknown
    for (int k = 1; k <= 5; ++k) acc.add(k, header(0.1 * k, 3, 0), empty.arrays());
    const proto::Fields f = acc.fields();
    EXPECT_EQ(f.snapshots_used, 4);
    EXPECT_NEAR(f.averaged_time, 0.4, 1e-12);
    EXPECT_NEAR(f.transient_end, 0.1, 1e-12);
    EXPECT_EQ(f.crossed, 12);
  }
}

TEST(AccumTransient, AutomaticDetectionEndsAfterARampNotDuringIt) {
  BinningSpec sp;  // transient_time < 0: automatic, window 5
  const int w = sp.transient_window;
  RunAccumulator acc(sp, run_info(3, 10, 2, 0.01));
  std::mt19937_64 rng(61);
  std::poisson_distribution<int> plateau(1000);
  const int zero_end = 20, ramp_end = 60;  // rate 0, then rising by 25 per snapshot, then 1000
  int ended_at = -1;
  for (int k = 1; k <= 120; ++k) {
    const int c = k <= zero_end ? 0 : k <= ramp_end ? 25 * (k - zero_end) : plateau(rng);
    Snap s;
    s.push(0, 0, 2 * d, -0.5);
    acc.add(k, header(0.01 * k, c, 0), s.arrays());
    const proto::Fields f = acc.fields();
    if (f.transient_done && ended_at < 0) {
      ended_at = k;
      EXPECT_NEAR(f.transient_end, 0.01 * k, 1e-12);
      EXPECT_EQ(f.snapshots_used, 0);  // the detecting snapshot is not averaged
    }
    if (!f.transient_done) {
      EXPECT_EQ(f.snapshots_used, 0);
      EXPECT_TRUE(std::isnan(f.W));
    }
  }
  ASSERT_GT(ended_at, ramp_end);
  EXPECT_LE(ended_at, ramp_end + 2 * w + 5);
  const proto::Fields f = acc.fields();
  EXPECT_TRUE(f.transient_auto);
  EXPECT_EQ(f.snapshots_used, 120 - ended_at);
  EXPECT_NEAR(f.W_grains, 1000 / 0.01, 5 * std::sqrt(1000.0 * (120 - ended_at)) / (0.01 * (120 - ended_at)));
}

// ---------------------------------------------------------------- sequence numbers

TEST(AccumSequence, GapsAreCountedAndDuplicatesIgnored) {
  BinningSpec sp;
  sp.transient_time = 0;
  RunAccumulator acc(sp, run_info(3, 10, 2, 0.1));
  Snap s;
  s.push(0, 0, 2 * d, -1);
  const int seqs[] = {3, 4, 5, 7, 8, 8, 6, 12};
  double t = 0;
  for (int q : seqs) acc.add(q, header(t += 0.1), s.arrays());
  const proto::Fields f = acc.fields();
  EXPECT_EQ(f.gaps, 2 + 1 + 3);  // 1-2 before the first, 6, 9-11
  EXPECT_EQ(f.last_seq, 12);
  EXPECT_EQ(f.snapshots_total, 6);  // the repeated 8 and the late 6 are ignored
  EXPECT_EQ(acc.snapshots(), 6);
  EXPECT_EQ(f.snapshots_used, 6);
}

TEST(AccumSequence, MoveKeepsTheState) {
  BinningSpec sp;
  sp.transient_time = 0;
  RunAccumulator a(sp, run_info(3, 10, 2, 0.1));
  Snap s;
  s.push(0, 0, 2 * d, -1);
  a.add(1, header(0.1), s.arrays());
  RunAccumulator b(std::move(a));
  b.add(2, header(0.2), s.arrays());
  EXPECT_EQ(b.fields().snapshots_used, 2);
}

}  // namespace
}  // namespace siloflow::collector
