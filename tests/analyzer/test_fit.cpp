// The analyzer's numerical parts against closed forms: least squares and its
// sandwich errors, the bin-correlation model against the statistics of
// independent grains, the one-sided derivative, and every estimate of a run and
// of a study on exact (noise-free) fields; degenerate inputs give notes, not NaN.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "analyzer/synthetic.hpp"
#include "siloflow/analyzer/bin_covariance.hpp"
#include "siloflow/analyzer/fit.hpp"
#include "siloflow/analyzer/run_analysis.hpp"
#include "siloflow/analyzer/study_analysis.hpp"

namespace siloflow::analyzer {
namespace {

using testing::exact_update;
using testing::SyntheticStudy;

TEST(Fit, ExpectedChi2OfBatchMeansErrorsIsStudentsT) {
  // Right errors estimated from B batch means: the mean of (mean / sem)^2 over many
  // draws is nu / (nu - 2), nu = B - 1 (a Student t with nu dof), not 1 and not
  // nu / (nu - 1). Monte Carlo, 200,000 draws: sd of the mean 0.006 (B = 8).
  std::mt19937_64 rng(17);
  std::normal_distribution<double> n01;
  for (const long B : {8L, 16L}) {
    double sum = 0;
    const int draws = 200000;
    for (int t = 0; t < draws; ++t) {
      double s1 = 0, s2 = 0;
      for (long b = 0; b < B; ++b) {
        const double x = n01(rng);
        s1 += x;
        s2 += x * x;
      }
      const double m = s1 / B, var = (s2 - B * m * m) / (B - 1);
      sum += m * m / (var / B);
    }
    EXPECT_NEAR(sum / draws, expected_chi2_per_dof(B), 0.03) << B << " batches";
  }
  EXPECT_NEAR(expected_chi2_per_dof(8), 1.4, 1e-12);
  EXPECT_NEAR(expected_chi2_per_dof(std::vector<long>{8, 16}), 0.5 * (1.4 + 15.0 / 13.0), 1e-12);
  EXPECT_TRUE(std::isnan(expected_chi2_per_dof(3))) << "t^2 has no mean for nu <= 2";
  EXPECT_TRUE(std::isnan(expected_chi2_per_dof(std::vector<long>{})));
}

TEST(Fit, LineMatchesTheClosedForm) {
  // y = 3 x + 2 at x = 1, 2, 3 with unit errors: var a = S/Delta = 1/2,
  // var b = Sxx/Delta = 14/6, cov = -Sx/Delta = -1.
  const auto f = fit_line({1, 2, 3}, {5, 8, 11}, {1, 1, 1});
  ASSERT_TRUE(f);
  EXPECT_NEAR(f->slope, 3, 1e-12);
  EXPECT_NEAR(f->intercept, 2, 1e-12);
  EXPECT_NEAR(f->var_slope, 0.5, 1e-12);
  EXPECT_NEAR(f->var_intercept, 14.0 / 6, 1e-12);
  EXPECT_NEAR(f->cov, -1, 1e-12);
  EXPECT_NEAR(f->chi2, 0, 1e-20);
  EXPECT_EQ(f->dof, 1);
  EXPECT_FALSE(fit_line({2, 2, 2}, {1, 2, 3}, {1, 1, 1})) << "all x equal: no slope";
  EXPECT_FALSE(fit_line({1, 2}, {1, 2}, {1, 0})) << "a zero error";
  EXPECT_FALSE(fit_line({1}, {1}, {1}));
}

TEST(Fit, SandwichErrorOfCorrelatedData) {
  // the mean of two values with unit variances and correlation rho: (y1+y2)/2,
  // variance (1 + rho)/2
  for (double rho : {0.0, 0.5, 0.9}) {
    Eigen::MatrixXd X(2, 1), S(2, 2);
    X << 1, 1;
    S << 1, rho, rho, 1;
    Eigen::VectorXd y(2);
    y << 1.0, 2.0;
    const auto f = weighted_fit(X, y, S);
    ASSERT_TRUE(f);
    EXPECT_NEAR(f->beta(0), 1.5, 1e-12);
    EXPECT_NEAR(f->cov(0, 0), (1 + rho) / 2, 1e-12);
  }
}

TEST(Fit, OneSidedQuadraticDerivativeIsExactOnAQuadratic) {
  // v(z) = 2 - 3 z + 0.7 z^2 sampled on z = 0 .. 2 only: the derivative at the
  // boundary z = 0 is -3, at z = 1 it is -1.6
  Eigen::VectorXd z(9), v(9);
  for (int i = 0; i < 9; ++i) z(i) = 0.25 * i, v(i) = 2 - 3 * z(i) + 0.7 * z(i) * z(i);
  const Eigen::MatrixXd S = Eigen::MatrixXd::Identity(9, 9) * 1e-4;
  auto f = polynomial_fit(z, v, S, 2);
  ASSERT_TRUE(f);
  EXPECT_NEAR(f->beta(1), -3, 1e-10);
  f = polynomial_fit((z.array() - 1.0).matrix(), v, S, 2);
  EXPECT_NEAR(f->beta(0), 2 - 3 + 0.7, 1e-10);
  EXPECT_NEAR(f->beta(1), -1.6, 1e-10);
  // a first-degree one-sided fit is biased by v'' w / 2 (here 0.7 * 2 / 2): why degree 2 is the default
  f = polynomial_fit(z, v, S, 1);
  EXPECT_NEAR(f->beta(1), -3 + 0.7 * 2, 1e-10);
  // through-the-origin model: v - 2 = -3 z + 0.7 z^2
  f = polynomial_fit(z, (v.array() - 2).matrix(), S, 2, false);
  EXPECT_NEAR(f->beta(0), -3, 1e-10);
  EXPECT_NEAR(f->beta(1), 0.7, 1e-10);
}

// The overlap model against the correlation of bin means of independent,
// uniformly placed grains with independent velocities (Monte Carlo).
TEST(BinCovariance, OverlapCorrelationMatchesIndependentGrains) {
  for (int dim : {2, 3}) {
    proto::Fields F;
    F.dim = dim;
    const double d = 1.0, hz = dim == 2 ? 0.75 : 0.5;
    F.r = {0.0, 0.5, 1.0, 3.0, 3.5};
    F.z = {0.0, 0.5};
    F.r_half = 0.5 * d;
    F.z_half = hz;
    const BinCovariance model(F, -1);
    const int nr = 5;
    // pairs: (r 0, r 0.5), (r 3, r 3.5), (z 0, z 0.5) at r 3, diagonal (r 3 z 0, r 3.5 z 0.5)
    const std::vector<std::pair<int, int>> pairs{{0, 1}, {3, 4}, {3, nr + 3}, {3, nr + 4}, {0, 2}};
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(0, 1);
    std::normal_distribution<double> g(0, 1);
    const int trials = 6000;
    std::vector<std::array<double, 5>> sums(pairs.size(), {0, 0, 0, 0, 0});  // a, b, aa, bb, ab
    for (int t = 0; t < trials; ++t) {
      std::vector<double> s(10, 0.0), n(10, 0.0);
      // grains in r < 4.5, z in [-0.75, 1.25): density 40 per unit measure
      const int N = dim == 2 ? 40 * 9 * 2 : 40 * 64;
      for (int i = 0; i < N; ++i) {
        const double r = dim == 2 ? 4.5 * u(rng) : 4.5 * std::sqrt(u(rng));
        const double z = -0.75 + 2.0 * u(rng);
        const double v = g(rng);
        for (int k = 0; k < 2; ++k)
          for (int j = 0; j < nr; ++j)
            if (r >= std::max(F.r[j] - 0.5, 0.0) && r < F.r[j] + 0.5 && z >= F.z[k] - hz && z < F.z[k] + hz)
              s[k * nr + j] += v, n[k * nr + j] += 1;
      }
      for (std::size_t p = 0; p < pairs.size(); ++p) {
        const double a = s[pairs[p].first] / n[pairs[p].first], b = s[pairs[p].second] / n[pairs[p].second];
        sums[p][0] += a, sums[p][1] += b, sums[p][2] += a * a, sums[p][3] += b * b, sums[p][4] += a * b;
      }
    }
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      const auto& q = sums[p];
      const double ma = q[0] / trials, mb = q[1] / trials;
      const double c = (q[4] / trials - ma * mb) / std::sqrt((q[2] / trials - ma * ma) * (q[3] / trials - mb * mb));
      // Monte Carlo error of a correlation ~ (1 - c^2)/sqrt(trials) < 0.013
      EXPECT_NEAR(model.correlation(pairs[p].first, pairs[p].second), c, 0.03)
          << "dim " << dim << " bins " << pairs[p].first << ", " << pairs[p].second;
    }
  }
  // the values the header states: adjacent default bins share half
  proto::Fields F;
  F.dim = 2;
  F.r = {0, 0.5, 1, 1.5};
  F.z = {0, 0.5};
  F.r_half = 0.5;
  F.z_half = 0.75;
  const BinCovariance m(F, -1);
  EXPECT_NEAR(m.correlation(2, 3), 0.5, 1e-12);
  EXPECT_NEAR(m.correlation(2, 4 + 2), 2.0 / 3, 1e-12);
  EXPECT_NEAR(m.correlation(0, 1), 0.5 / std::sqrt(0.5), 1e-12);
}

AnalysisSpec exact_spec() { return AnalysisSpec{}; }

TEST(RunAnalysis, ExactFieldGivesTheInputs) {
  for (int dim : {2, 3}) {
    SyntheticStudy st;
    st.dim = dim;
    if (dim == 3) st.g_lambda = 26.3, st.k2 = -1.0;
    const double R = 12 * st.d;
    const auto a = analyze_run(exact_update(st, R), exact_spec());
    ASSERT_TRUE(a.flowing) << (a.notes.empty() ? "" : a.notes[0]);
    EXPECT_NEAR(a.v0.value, st.v0(R), 1e-12);
    EXPECT_NEAR(a.v0.err, 1e-3 * std::fabs(st.v0(R)), 1e-15);
    // the boundary condition holds exactly in this field, and the one-sided quadratic is exact on it
    EXPECT_NEAR(a.a_eff00_over_g.value, -1.0, 1e-9) << "dim " << dim;
    EXPECT_GT(a.a_eff00_over_g.err, 0);
    EXPECT_NEAR(a.dvdz00.value, -st.v0(R) / (st.lambda() * st.R_z(R)), 1e-9);
    // a_eff away from the axis and the plane: v0^2 / R_z f f_y
    const int nr = static_cast<int>(a.fields.r.size());
    const int ir = 6, k = 10;  // r = 3 d, z = 5 d
    const double x = a.fields.r[ir] / st.R_r(R), y = a.fields.z[k] / st.R_z(R);
    const double q = 1 - y / (2 * st.lambda());
    const double fy = std::pow(1 - x * x, st.nu) * (-q / st.lambda());
    EXPECT_NEAR(a.a_eff[k * nr + ir], st.v0(R) * st.v0(R) / st.R_z(R) * st.f(x, y) * fy, 1e-9);
    EXPECT_NEAR(a.nu.value, st.nu, 1e-9);
    EXPECT_NEAR(a.f[k * nr + ir], st.f(x, y), 1e-12);
    // W from the profile: the tile sum of the exact (unsmoothed) profile is a quadrature of the integral
    EXPECT_NEAR(a.W_profile.value / st.W(R), 1.0, 0.05) << "dim " << dim;
    EXPECT_NEAR(a.W_flux.value, a.W_profile.value, 1e-12 * a.W.value);
    EXPECT_NEAR(a.W.value, st.W(R), 1e-15);
    EXPECT_TRUE(a.converged) << a.convergence;
  }
}

// Polydisperse grains weigh more on average than one of diameter d (1 + p^2 times for
// diameters uniform in d(1 +- p)): W_profile takes the mean mass of the grains that
// crossed, W / W_grains, so the same number flux gives a mass flow that much larger.
TEST(RunAnalysis, FlowRateFromTheProfileUsesTheMeanMassOfTheCrossingGrains) {
  SyntheticStudy st;
  const double R = 12 * st.d;
  auto mono = exact_update(st, R);
  mono.fields.W_grains = mono.fields.W / st.mass();  // monodisperse: the crossings' mean mass is the nominal one
  auto poly = mono;
  poly.fields.W = 1.01 * mono.fields.W;  // p = 0.1: the same grains per second, 1 % more mass each
  const auto a = analyze_run(mono, exact_spec()), b = analyze_run(poly, exact_spec());
  ASSERT_TRUE(a.W_profile.ok() && b.W_profile.ok());
  EXPECT_NEAR(b.W_profile.value / a.W_profile.value, 1.01, 1e-12);
  EXPECT_NEAR(b.W_profile.value / b.W.value, a.W_profile.value / a.W.value, 1e-12);
  // no grain crossed yet: the nominal mass
  auto early = mono;
  early.fields.W_grains = 0;
  EXPECT_NEAR(analyze_run(early, exact_spec()).W_profile.value, a.W_profile.value, 1e-12 * a.W_profile.value);
}

// collapse_by_height says up to which height the runs lie on one curve: fields that obey
// the scaling form below z = R and break it above (by an amount that grows with R, so
// no k2 can absorb it) leave the collapse over z <= R/2 and R as it was and spoil the
// one over z <= 2 R.
TEST(Study, CollapseByHeightFindsWhereTheScalingFormStopsHolding) {
  SyntheticStudy st;
  std::vector<RunAnalysis> exact, broken;
  for (double Rd : {8.0, 10.0, 12.0, 15.0}) {
    const double R = Rd * st.d;
    auto u = exact_update(st, R, 1e-2);
    exact.push_back(analyze_run(u, exact_spec()));
    auto& F = u.fields;
    const std::size_t nr = F.r.size();
    for (std::size_t k = 0; k < F.z.size(); ++k)
      if (F.z[k] > R)
        for (std::size_t i = 0; i < nr; ++i) F.vz_mean[k * nr + i] *= 1 + 0.2 * (F.z[k] / R - 1) * (Rd / 10);
    broken.push_back(analyze_run(u, exact_spec()));
  }
  const auto a = analyze_study(exact, exact_spec()), b = analyze_study(broken, exact_spec());
  ASSERT_EQ(a.collapse_by_height.size(), 3u);
  ASSERT_EQ(b.collapse_by_height.size(), 3u);
  for (int h = 0; h < 3; ++h) {
    EXPECT_EQ(a.collapse_by_height[h].z_max_R, std::vector<double>({0.5, 1.0, 2.0})[h]);
    EXPECT_EQ(a.collapse_by_height[h].dof, b.collapse_by_height[h].dof);
  }
  EXPECT_LT(a.collapse_by_height[0].dof, a.collapse_by_height[1].dof);
  EXPECT_LT(a.collapse_by_height[1].dof, a.collapse_by_height[2].dof);
  for (int h = 0; h < 2; ++h)
    EXPECT_NEAR(b.collapse_by_height[h].chi2_per_dof, a.collapse_by_height[h].chi2_per_dof,
                1e-9 * (1 + a.collapse_by_height[h].chi2_per_dof));
  // exact fields lie on one curve to far better than their 1 % errors; the broken ones
  // do not, at that precision, once the bins above R are in
  EXPECT_LT(a.collapse_by_height[2].chi2_per_dof, 0.01);
  EXPECT_GT(b.collapse_by_height[2].chi2_per_dof, 1.0);
}

TEST(Study, ExactFieldsGiveTheInputs) {
  for (int dim : {2, 3}) {
    SyntheticStudy st;
    st.dim = dim;
    if (dim == 3) st.g_lambda = 26.3, st.k2 = -1.0, st.nu = 0.7;
    std::vector<RunAnalysis> runs;
    for (double Rd : {8.0, 10.0, 15.0, 20.0, 25.0})
      runs.push_back(analyze_run(exact_update(st, Rd * st.d), exact_spec()));
    const auto s = analyze_study(runs, exact_spec());
    EXPECT_NEAR(s.g_lambda.value, st.g_lambda, 1e-9 * st.g_lambda);
    EXPECT_NEAR(s.k2.value, st.k2, 1e-9);
    EXPECT_NEAR(s.lambda.value, st.lambda(), 1e-9);
    EXPECT_NEAR(s.fit_chi2, 0, 1e-12);
    EXPECT_EQ(s.fit_dof, 3);
    EXPECT_GT(s.g_lambda.err, 0);
    EXPECT_GT(s.k2.err, 0);
    // f collapses exactly at the true k2 (up to bilinear interpolation), not at another
    EXPECT_LT(s.collapse_chi2_per_dof.value, 0.05) << "dim " << dim;
    EXPECT_GT(collapse_quality(s.runs, st.k2 + 1, exact_spec()).per_dof(), 20 * s.collapse_chi2_per_dof.value);
    EXPECT_GT(collapse_quality(s.runs, st.k2 + 1, exact_spec()).per_dof(), 1.0);
    ASSERT_TRUE(s.collapse_k2.ok()) << s.collapse_k2.note;
    EXPECT_NEAR(s.collapse_k2.value, st.k2, 0.02);
    EXPECT_NEAR(s.lambda_from_slope.value, st.lambda(), 1e-6 * st.lambda());
    EXPECT_NEAR(s.C1.value, st.C1(), 1e-9 * st.C1());
    EXPECT_NEAR(s.nu.value, st.nu, 1e-9);
    EXPECT_TRUE(s.beverloo_C.ok() && s.beverloo_k.ok());
    EXPECT_TRUE(s.converged) << s.convergence;
  }
}

TEST(Study, BeverlooFitRecoversItsConstants) {
  // W = C rho sqrt(g) (R - k d)^(D - 1/2) exactly
  for (int dim : {2, 3}) {
    SyntheticStudy st;
    st.dim = dim;
    const double C = 0.58, k = 1.4;
    std::vector<RunAnalysis> runs;
    for (double Rd : {6.0, 9.0, 14.0, 22.0}) {
      auto u = exact_update(st, Rd * st.d);
      u.fields.W = C * st.flow_rho() * std::sqrt(st.g) * std::pow((Rd - k) * st.d, dim - 0.5);
      u.fields.W_err = 1e-3 * u.fields.W;
      runs.push_back(analyze_run(u, exact_spec()));
    }
    const auto s = analyze_study(runs, exact_spec());
    EXPECT_NEAR(s.beverloo_C.value, C, 1e-9);
    EXPECT_NEAR(s.beverloo_k.value, k, 1e-9);
    EXPECT_NEAR(s.beverloo_chi2, 0, 1e-12);
  }
}

TEST(Study, DegenerateInputsSayWhatCannotBeEstimated) {
  SyntheticStudy st;
  // one radius
  auto one = analyze_study({analyze_run(exact_update(st, 10 * st.d), exact_spec())}, exact_spec());
  EXPECT_FALSE(one.g_lambda.ok());
  EXPECT_NE(one.g_lambda.note.find("two radii"), std::string::npos) << one.g_lambda.note;
  EXPECT_FALSE(one.collapse_chi2_per_dof.ok());
  EXPECT_FALSE(one.C1.ok());
  EXPECT_FALSE(one.beverloo_C.ok());
  EXPECT_TRUE(one.lambda_from_slope.ok()) << "lambda from the slope needs one run (with R_z = R)";
  EXPECT_FALSE(one.converged);
  // a run with no flow: v_z(0,0) = 0 within its error, nothing crossed
  auto still = exact_update(st, 10 * st.d);
  for (auto& v : still.fields.vz_mean) v = 0;
  still.fields.W = 0;
  still.fields.crossed = 0;
  const auto a = analyze_run(still, exact_spec());
  EXPECT_FALSE(a.flowing);
  EXPECT_FALSE(a.a_eff00_over_g.ok());
  EXPECT_FALSE(a.a_eff00_over_g.note.empty());
  EXPECT_NE(a.W.note.find("no flow"), std::string::npos) << a.W.note;
  // empty bins (NaN means, as the collector sends them), including the centre
  auto holes = exact_update(st, 10 * st.d);
  for (std::size_t b = 0; b < holes.fields.bins(); b += 3) holes.fields.vz_mean[b] = kNaN;
  const auto h = analyze_run(holes, exact_spec());
  EXPECT_FALSE(h.v0.ok());
  EXPECT_NE(h.v0.note.find("no grain"), std::string::npos) << h.v0.note;
  // nothing averaged yet
  auto fresh = exact_update(st, 10 * st.d);
  fresh.fields.snapshots_used = 0;
  fresh.fields.transient_done = false;
  const auto fr = analyze_run(fresh, exact_spec());
  EXPECT_FALSE(fr.v0.ok());
  EXPECT_NE(fr.W.note.find("transient"), std::string::npos);
  // a study of these and a good run: the good one alone cannot make a line
  auto mixed = analyze_study({a, h, fr, analyze_run(exact_update(st, 12 * st.d), exact_spec())}, exact_spec());
  EXPECT_FALSE(mixed.g_lambda.ok());
  // no runs at all
  EXPECT_FALSE(analyze_study({}, exact_spec()).g_lambda.ok());
}

}  // namespace
}  // namespace siloflow::analyzer
