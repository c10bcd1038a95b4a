// Synthetic studies with a known g lambda, k2, nu, C1 and a_eff(0,0) = -g,
// with noise, through the collector's real accumulator and the analyzer: over
// many seeds the estimates scatter around the truth as their stated errors say
// (pulls (estimate - truth) / error: mean near 0, about 68% within one sigma),
// and the collapse quality is near 1 at the true k2 while a k2 several errors off
// (3 in 2D, 2 in 3D: several of its errors)
// raises the collapse chi2 by more than 25 in every seed (excluded at five sigma).
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "analyzer/synthetic.hpp"
#include "siloflow/analyzer/run_analysis.hpp"
#include "siloflow/analyzer/study_analysis.hpp"

namespace siloflow::analyzer {
namespace {

using testing::SyntheticStudy;

struct Pulls {
  std::map<std::string, std::vector<double>> p;
  std::map<std::string, bool> conservative;
  void add(const std::string& name, const Estimate& e, double truth, bool cons = false) {
    ASSERT_TRUE(e.ok() && e.has_err() && e.err > 0) << name << ": " << e.note;
    p[name].push_back((e.value - truth) / e.err);
    conservative[name] = cons;
  }
  // Three-sigma bands for n pulls of unit normal: mean |m| < 3/sqrt(n) (+0.1 for
  // the small binning biases), fraction within one sigma 0.683 +- 3 sqrt(0.683
  // 0.317 / n), rms 1 +- 3/sqrt(2n). A quantity whose error is conservative by
  // construction (an error part added in quadrature although correlated) only
  // has to stay below the upper rms bound and above 0.5.
  void check() const {
    for (const auto& [name, v] : p) {
      const double n = static_cast<double>(v.size());
      double m = 0, ss = 0, in1 = 0;
      for (double x : v) m += x, ss += x * x, in1 += std::fabs(x) < 1;
      m /= n;
      const double rms = std::sqrt(ss / n), frac = in1 / n;
      const double band = 3 * std::sqrt(0.683 * 0.317 / n), rband = 3 / std::sqrt(2 * n);
      std::printf("  %-18s n %3.0f  mean %+.2f  rms %.2f  within 1 sigma %.0f%%%s\n", name.c_str(), n, m, rms,
                  100 * frac, conservative.at(name) ? "  (conservative error)" : "");
      EXPECT_LT(std::fabs(m), 3 / std::sqrt(n) + 0.1) << name << " mean pull";
      EXPECT_LT(rms, 1 + rband) << name << " errors too small";
      if (conservative.at(name)) {
        EXPECT_GT(rms, 0.5) << name;
        continue;
      }
      EXPECT_GT(rms, 1 - rband) << name << " errors too large";
      EXPECT_GT(frac, 0.683 - band) << name;
      EXPECT_LT(frac, 0.683 + band) << name;
    }
  }
};

void run_pulls(const SyntheticStudy& st, const std::vector<double>& radii_d, int seeds, double wrong_k2) {
  AnalysisSpec spec;
  spec.aeff_r_max = 0.01;  // the a_eff field on the axis only (the pulls need a_eff(0,0))
  Pulls pulls;
  double q_true = 0, q_wrong = 0;
  int q_n = 0;
  for (int seed = 0; seed < seeds; ++seed) {
    std::vector<RunAnalysis> runs;
    for (std::size_t i = 0; i < radii_d.size(); ++i) {
      const double R = radii_d[i] * st.d;
      runs.push_back(analyze_run(st.fields(R, 1000 * seed + i + 1), spec));
      const auto& a = runs.back();
      pulls.add("v0", a.v0, st.v0(R));
      pulls.add("a_eff00/g", a.a_eff00_over_g, -1.0);
      pulls.add("W (crossings)", a.W, st.W(R));
      pulls.add("W (profile)", a.W_profile, st.W(R));
      pulls.add("nu", a.nu, st.nu);
    }
    const auto s = analyze_study(runs, spec);
    pulls.add("g lambda", s.g_lambda, st.g_lambda);
    pulls.add("k2", s.k2, st.k2);
    pulls.add("C1", s.C1, st.C1());
    pulls.add("k2 (collapse)", s.collapse_k2, st.k2);
    pulls.add("lambda (slope)", s.lambda_from_slope, st.lambda(), true);
    // the collapse: chi2/dof near 1 at the true k2; a k2 `wrong_k2` off is excluded
    // (chi2 up by more than 25, five sigma) in every seed
    const auto qt = collapse_quality(s.runs, st.k2, spec), qw = collapse_quality(s.runs, st.k2 + wrong_k2, spec);
    q_true += qt.per_dof(), q_wrong += qw.per_dof(), ++q_n;
    EXPECT_GT(qw.chi2 - qt.chi2, 25) << "seed " << seed;
  }
  pulls.check();
  q_true /= q_n, q_wrong /= q_n;
  std::printf("  collapse chi2/dof: %.3f at the true k2, %.3f at k2 + %g\n", q_true, q_wrong, wrong_k2);
  EXPECT_GT(q_true, 0.9);
  EXPECT_LT(q_true, 1.1);
}

TEST(AnalyzerPulls, QuasiTwoDimensional) {
  SyntheticStudy st;  // 2D, g lambda 48.7, k2 0.1 (the paper's 2D values), nu 0.5
  st.noise = 0.15;
  run_pulls(st, {8, 14, 22}, 60, 3.0);
}

// The flow's common mode: every snapshot's field scaled by (1 + eps), eps with
// sd 0.1. The errors of v0, W and g lambda grow with it (batch means see it);
// the scaled field f, the collapse and the slope are immune, and their errors
// must say so (bin_covariance.hpp).
TEST(AnalyzerPulls, QuasiTwoDimensionalWithCommonFluctuations) {
  SyntheticStudy st;
  st.noise = 0.15;
  st.common = 0.1;
  run_pulls(st, {8, 14, 22}, 60, 3.0);
}

TEST(AnalyzerPulls, ThreeDimensional) {
  SyntheticStudy st;
  st.dim = 3;
  st.g_lambda = 26.3;
  st.k2 = -1.0;
  st.nu = 0.7;
  st.n = 1.1;  // about the grains per d^3 of a packing of 0.58
  st.snapshots = 100;
  run_pulls(st, {5, 8, 12}, 40, 2.0);
}

}  // namespace
}  // namespace siloflow::analyzer
