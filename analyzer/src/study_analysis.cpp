#include "siloflow/analyzer/study_analysis.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "siloflow/analyzer/fit.hpp"

namespace siloflow::analyzer {
namespace {

// The bins of the collapse: per run the sublattice of disjoint windows (so
// their errors are independent), fixed for the whole k2 scan.
struct Collapse {
  struct Pt {
    double x, z, f, var, u;  // r/R_r, z [m], f, own variance of f, coherent v0 part of the error of f
  };
  std::vector<std::vector<Pt>> runs;  // per flowing run
  std::vector<double> R, d;
  double k2_lo = 0, k2_hi = 0;
  int px = 4, pz = 4;
  std::size_t points = 0;
};

double R_z(const RunAnalysis& r, double k2) { return r.R + k2 * r.d; }

Collapse make_collapse(const std::vector<const RunAnalysis*>& runs, const AnalysisSpec& spec) {
  Collapse c;
  c.px = spec.collapse_degree_r;
  c.pz = spec.collapse_degree_z;
  if (runs.size() < 2) return c;
  double Rmin = runs[0]->R;
  for (auto* r : runs) Rmin = std::min(Rmin, r->R);
  c.k2_lo = std::max(spec.k2_scan_min, 1.0 - Rmin / runs[0]->d);  // keep R_z >= d
  c.k2_hi = spec.k2_scan_max;
  for (auto* r : runs) {
    const auto& F = r->fields;
    const int nr = static_cast<int>(F.r.size()), nz = static_cast<int>(F.z.size());
    const double dr = nr > 1 ? F.r[1] - F.r[0] : 1, dz = nz > 1 ? F.z[1] - F.z[0] : 1;
    const int sr = std::max(1, static_cast<int>(std::lround(2 * F.r_half / dr)));
    const int sz = std::max(1, static_cast<int>(std::lround(2 * F.z_half / dz)));
    const double zmax = spec.collapse_z_max * r->R;  // fixed for the scan (y = z / R_z moves with k2)
    std::vector<Collapse::Pt> pts;
    const double v0 = r->v0.value, s0 = r->error_model.noise_sd(r->k0 * static_cast<int>(r->fields.r.size()));
    for (int k = r->k0; k < nz && F.z[k] <= zmax + 1e-9 * r->d; k += sz)
      for (int i = 0; i < nr && F.r[i] <= spec.collapse_r_max * r->R_r + 1e-9 * r->d; i += sr) {
        if (i == 0 && k == r->k0) continue;  // f(0,0) = 1 by definition
        const int b = k * nr + i;
        const auto v = r->f_bin(b);
        if (!v) continue;
        const double own = r->error_model.noise_sd(b) / v0;  // the common mode cancels in f (bin_covariance.hpp)
        pts.push_back({F.r[i] / r->R_r, F.z[k], v->value, own * own, -v->value * s0 / v0});
      }
    c.points += pts.size();
    c.runs.push_back(std::move(pts));
    c.R.push_back(r->R);
    c.d.push_back(r->d);
  }
  return c;
}

struct MasterFit {
  CollapseQuality q;
  bool ok = false;
};

// The master curve F(x, y) = 1 + sum c_ab x^(2a) y^b ((a, b) != (0, 0), a <= px,
// b <= pz) fitted to every run's f at y = z / R_z(k2) by generalised least
// squares; each run's covariance is diagonal (disjoint bins) plus the rank-one
// part of its v0 error, inverted by Sherman-Morrison.
MasterFit evaluate(const Collapse& c, double k2) {
  MasterFit m;
  const int p = (c.px + 1) * (c.pz + 1) - 1;
  if (c.runs.size() < 2 || static_cast<int>(c.points) < 2 * p) return m;  // at least as many dof as parameters
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(p, p);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(p);
  std::vector<Eigen::MatrixXd> Xs;
  std::vector<Eigen::VectorXd> ys, ws, dinv;
  std::vector<double> dens;
  for (std::size_t j = 0; j < c.runs.size(); ++j) {
    const auto& pts = c.runs[j];
    const int n = static_cast<int>(pts.size());
    const double rz = c.R[j] + k2 * c.d[j];
    Eigen::MatrixXd X(n, p);
    Eigen::VectorXd y(n), Di(n), u(n);
    for (int i = 0; i < n; ++i) {
      const double x2 = pts[i].x * pts[i].x, yy = pts[i].z / rz;
      int col = 0;
      double xa = 1;
      for (int a = 0; a <= c.px; ++a, xa *= x2) {
        double yb = 1;
        for (int b = 0; b <= c.pz; ++b, yb *= yy)
          if (a || b) X(i, col++) = xa * yb;
      }
      y(i) = pts[i].f - 1;
      Di(i) = 1 / pts[i].var;
      u(i) = pts[i].u;
    }
    const Eigen::VectorXd w = Di.cwiseProduct(u);
    const double den = 1 + u.dot(w);
    // Sigma^{-1} X = D^{-1} X - w (w^T X) / den
    const Eigen::MatrixXd SiX = Di.asDiagonal() * X - w * (w.transpose() * X) / den;
    M += X.transpose() * SiX;
    rhs += SiX.transpose() * y;
    Xs.push_back(std::move(X));
    ys.push_back(std::move(y));
    ws.push_back(w);
    dinv.push_back(std::move(Di));
    dens.push_back(den);
  }
  Eigen::LDLT<Eigen::MatrixXd> ldlt(M);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0)) return m;
  const Eigen::VectorXd beta = ldlt.solve(rhs);
  for (std::size_t j = 0; j < Xs.size(); ++j) {
    const Eigen::VectorXd r = ys[j] - Xs[j] * beta;
    const double rw = ws[j].dot(r);
    m.q.chi2 += r.dot(dinv[j].cwiseProduct(r)) - rw * rw / dens[j];
  }
  m.q.dof = static_cast<int>(c.points) - p;
  m.ok = true;
  return m;
}

std::vector<const RunAnalysis*> flowing(const std::vector<RunAnalysis>& runs, int dim, double d) {
  std::vector<const RunAnalysis*> out;
  for (const auto& r : runs)
    if (r.flowing && r.dim == dim && std::fabs(r.d - d) <= 1e-9 * d) out.push_back(&r);
  return out;
}

// The collapse at the fitted k2: chi2/dof of one master curve through every run's
// scaled profile.
void collapse_at_k2(StudyAnalysis& s, const Collapse& col, const AnalysisSpec& spec) {
  if (s.k2.ok()) {
    const auto q = evaluate(col, s.k2.value).q;
    s.collapse_dof = q.dof;
    s.collapse_chi2_per_dof =
        q.dof > 0
            ? Estimate{q.per_dof(), kNaN, {}}
            : Estimate::none(fmt::format("too few bins with data for the master curve ({} for {} parameters)",
                                         col.points, (spec.collapse_degree_r + 1) * (spec.collapse_degree_z + 1) - 1));
  } else {
    s.collapse_chi2_per_dof = Estimate::none("k2 is not known: " + s.k2.note);
  }
}

// The same collapse over z <= h R for h = 1/2, 1, 2: the height up to which the runs
// lie on one curve (in our silos about R/2 in 2D and R in 3D, docs/VALIDATION.md).
void collapse_by_height(StudyAnalysis& s, const std::vector<const RunAnalysis*>& used, const AnalysisSpec& spec) {
  if (!s.k2.ok()) return;
  for (const double h : {0.5, 1.0, 2.0}) {
    if (h == spec.collapse_z_max) {  // the study's own collapse region: already evaluated (collapse_at_k2)
      if (s.collapse_dof > 0) s.collapse_by_height.push_back({h, s.collapse_chi2_per_dof.value, s.collapse_dof});
      continue;
    }
    AnalysisSpec at = spec;
    at.collapse_z_max = h;
    const auto q = evaluate(make_collapse(used, at), s.k2.value).q;
    if (q.dof > 0) s.collapse_by_height.push_back({h, q.per_dof(), q.dof});
  }
}

// k2 of the best collapse: chi2 scanned over k2, its minimum by a parabola through the
// three lowest points, the error where chi2 has risen by max(1, chi2/dof) on each side.
void scan_collapse_k2(StudyAnalysis& s, const Collapse& col, const AnalysisSpec& spec) {
  std::vector<double> chi2;
  for (double k = col.k2_lo; k <= col.k2_hi + 1e-9; k += spec.k2_scan_step) {
    const auto fit = evaluate(col, k);
    if (!fit.ok) continue;
    const auto& q = fit.q;
    s.scan_k2.push_back(k);
    s.scan_chi2_per_dof.push_back(q.per_dof());
    chi2.push_back(q.chi2);
  }
  if (chi2.size() < 3) {
    s.collapse_k2 = Estimate::none("too few bins with data for the master curve");
  } else {
    const auto i0 = static_cast<std::size_t>(std::min_element(chi2.begin(), chi2.end()) - chi2.begin());
    if (i0 == 0 || i0 + 1 == chi2.size()) {
      s.collapse_k2 = Estimate::none(fmt::format(
          "the collapse is best at the edge of the scanned range k2 = {:.3g} .. {:.3g}", col.k2_lo, col.k2_hi));
    } else {
      // parabola through the three points around the minimum
      const double h = s.scan_k2[i0 + 1] - s.scan_k2[i0];
      const double c0 = chi2[i0 - 1], c1 = chi2[i0], c2 = chi2[i0 + 1];
      const double den = c0 - 2 * c1 + c2;
      const double shift = den > 0 ? 0.5 * h * (c0 - c2) / den : 0.0;
      const double kmin = s.scan_k2[i0] + std::clamp(shift, -h, h);
      const double cmin = std::min(c1, c1 - (c0 - c2) * (c0 - c2) / (8 * std::max(den, 1e-300)));
      const double qmin = s.scan_chi2_per_dof[i0];
      const double level = cmin + std::max(1.0, qmin);
      auto crossing = [&](int dir) -> double {
        for (long i = static_cast<long>(i0); i >= 0 && i < static_cast<long>(chi2.size()); i += dir) {
          if (chi2[i] >= level) {
            const long j = i - dir;
            const double t = (level - chi2[j]) / (chi2[i] - chi2[j]);
            return s.scan_k2[j] + t * (s.scan_k2[i] - s.scan_k2[j]);
          }
        }
        return kNaN;
      };
      const double lo = crossing(-1), hi = crossing(+1);
      s.collapse_k2 = std::isfinite(lo) && std::isfinite(hi)
                          ? Estimate::of(kmin, 0.5 * (hi - lo))
                          : Estimate{kmin, kNaN, "chi2 does not rise by the error level inside the scanned range"};
    }
  }
}

// v0^2 = g lambda (R + k2 d): the weighted line through the runs' v_z(0,0)^2.
void fit_v0_line(StudyAnalysis& s, const std::vector<const RunAnalysis*>& used) {
  std::map<double, int> radii;
  for (auto* r : used) ++radii[r->R];
  const std::string few = radii.size() < 2 ? fmt::format("{} flowing run(s) at {} radius: a line in R needs two radii",
                                                         used.size(), radii.size())
                                           : "";
  std::optional<LineFit> line;
  if (radii.size() >= 2) {
    std::vector<double> x, y, e;
    for (auto* r : used) {
      x.push_back(r->R);
      y.push_back(r->v0.value * r->v0.value);
      e.push_back(2 * std::fabs(r->v0.value) * r->v0.err);
    }
    line = fit_line(x, y, e);
  }
  if (line && line->slope > 0) {
    const double a = line->slope, b = line->intercept;
    const double ja = -b / (a * a * s.d), jb = 1 / (a * s.d);
    s.g_lambda = Estimate::of(a, std::sqrt(line->var_slope));
    s.k2 = Estimate::of(b / (a * s.d),
                        std::sqrt(ja * ja * line->var_slope + jb * jb * line->var_intercept + 2 * ja * jb * line->cov));
    s.cov_g_lambda_k2 = ja * line->var_slope + jb * line->cov;
    s.lambda = Estimate::of(a / s.g, s.g_lambda.err / s.g);
    s.fit_chi2 = line->chi2;
    s.fit_dof = line->dof;
    std::vector<long> batches;
    for (auto* r : used) batches.push_back(static_cast<long>(r->batches));
    s.fit_chi2_expected = expected_chi2_per_dof(batches);
    if (line->dof == 0) s.notes.push_back("two radii: the line passes through both, no goodness of fit");
  } else {
    const std::string why = !few.empty() ? few : "v_z(0,0)^2 does not grow with R: no positive slope g lambda";
    s.g_lambda = s.k2 = s.lambda = Estimate::none(why);
    s.notes.push_back(why);
  }
}

// lambda from the slope of the collapsed f(0, y) at y = 0 (y = z/R_z), with the error
// of k2 carried in; the boundary condition's pull against g lambda / g.
void fit_slope_lambda(StudyAnalysis& s, const std::vector<const RunAnalysis*>& used, const AnalysisSpec& spec) {
  auto slope_at = [&](double k2) -> std::optional<LinearFit> {
    struct Pt {
      double y, f;
      LinearForm form;
      const RunAnalysis* run;
    };
    std::vector<Pt> pts;
    for (auto* r : used) {
      const int nr = static_cast<int>(r->fields.r.size());
      for (std::size_t k = r->k0 + 1; k < r->fields.z.size(); ++k) {
        const double y = r->fields.z[k] / R_z(*r, k2);
        if (y > spec.derivative_window + 1e-12) break;
        if (auto v = r->f_bin(static_cast<int>(k) * nr)) pts.push_back({y, v->value, std::move(v->form), r});
      }
    }
    const int n = static_cast<int>(pts.size());
    if (n < 3) return std::nullopt;
    Eigen::VectorXd t(n), y(n);
    Eigen::MatrixXd S = Eigen::MatrixXd::Zero(n, n);
    for (int i = 0; i < n; ++i) {
      t(i) = pts[i].y;
      y(i) = pts[i].f - 1.0;
      for (int j = 0; j <= i; ++j)
        if (pts[i].run == pts[j].run) S(i, j) = S(j, i) = pts[i].run->cov(pts[i].form, pts[j].form);
    }
    return polynomial_fit(t, y, S, 2, false);
  };
  const double k2 = s.k2.ok() ? s.k2.value : 0.0;
  const auto fit = slope_at(k2);
  if (!fit || !(fit->beta(0) < 0)) {
    s.slope_f_z00 = s.lambda_from_slope = s.boundary_condition_pull = Estimate::none(
        fit ? "the collapsed f(0, z/R_z) does not fall with height at the aperture"
            : fmt::format("fewer than three points with data at 0 < z/R_z <= {}", spec.derivative_window));
  } else {
    const double sl = fit->beta(0);
    double var = fit->cov(0, 0);
    if (s.k2.ok() && s.k2.has_err()) {
      const double h = 0.05;
      const auto up = slope_at(k2 + h), down = slope_at(k2 - h);
      if (up && down) {
        const double ds = (up->beta(0) - down->beta(0)) / (2 * h);
        var += ds * ds * s.k2.err * s.k2.err;
      }
    }
    const double se = std::sqrt(var);
    s.slope_f_z00 = Estimate::of(sl, se);
    s.lambda_from_slope = Estimate::of(-1 / sl, se / (sl * sl));
    if (!s.k2.ok()) s.lambda_from_slope.note = "k2 unknown: R_z = R assumed";
    if (s.lambda.ok()) {
      const double e = std::hypot(s.lambda.err, s.lambda_from_slope.err);
      // (lambda from the slope - g lambda / g) / combined error
      s.boundary_condition_pull = Estimate{(s.lambda_from_slope.value - s.lambda.value) / e, kNaN, {}};
    } else {
      s.boundary_condition_pull = Estimate::none("g lambda is not known: " + s.g_lambda.note);
    }
  }
}

// The flow-rate laws from W of the crossings: Beverloo (C, k) and the paper's
// W = C1 rho sqrt(g) R_r^(D-1) R_z^(1/2) at the fitted k2.
void fit_flow_laws(StudyAnalysis& s, const std::vector<const RunAnalysis*>& used) {
  std::vector<const RunAnalysis*> wr;
  std::map<double, int> wradii;
  for (auto* r : used)
    if (r->W.ok() && r->W.has_err() && r->W.value > 0 && r->W.err > 0) wr.push_back(r), ++wradii[r->R];
  const double D = s.dim, scale = s.flow_rho * std::sqrt(s.g);
  if (wradii.size() < 2) {
    s.beverloo_C = s.beverloo_k =
        Estimate::none(fmt::format("{} radius with a measured flow rate: the Beverloo fit needs two", wradii.size()));
  } else {
    const double e = 1 / (D - 0.5);
    std::vector<double> x, y, sg;
    for (auto* r : wr) {
      x.push_back(r->R);
      y.push_back(std::pow(r->W.value, e));
      sg.push_back(e * std::pow(r->W.value, e - 1) * r->W.err);
    }
    const auto l = fit_line(x, y, sg);
    if (!l || !(l->slope > 0)) {
      s.beverloo_C = s.beverloo_k = Estimate::none("W^(1/(D-1/2)) does not grow with R");
    } else {
      const double a = l->slope, b = l->intercept;
      const double dCa = (D - 0.5) * std::pow(a, D - 1.5) / scale;
      const double dka = b / (a * a * s.d), dkb = -1 / (a * s.d);
      s.beverloo_C = Estimate::of(std::pow(a, D - 0.5) / scale, std::fabs(dCa) * std::sqrt(l->var_slope));
      s.beverloo_k = Estimate::of(
          -b / (a * s.d), std::sqrt(dka * dka * l->var_slope + dkb * dkb * l->var_intercept + 2 * dka * dkb * l->cov));
      s.beverloo_chi2 = l->chi2;
      s.beverloo_dof = l->dof;
    }
  }
  // the paper's law at k2: least squares through the origin, W = C1 X
  struct C1Fit {
    double c = kNaN, sum_wx2 = 0, chi2 = 0;
  };
  auto c1_at = [&](double k2) {
    C1Fit f;
    double swxw = 0;
    std::vector<double> X;
    for (auto* r : wr) {
      const double rz = R_z(*r, k2);
      if (!(rz > 0)) return C1Fit{};
      const double xi = std::pow(r->R_r, D - 1) * std::sqrt(rz) * scale;
      X.push_back(xi);
      const double w = 1 / (r->W.err * r->W.err);
      f.sum_wx2 += w * xi * xi;
      swxw += w * xi * r->W.value;
    }
    f.c = swxw / f.sum_wx2;
    for (std::size_t i = 0; i < wr.size(); ++i) f.chi2 += std::pow((wr[i]->W.value - f.c * X[i]) / wr[i]->W.err, 2);
    return f;
  };
  if (wr.empty()) {
    s.C1 = Estimate::none("no run with a measured flow rate");
  } else if (!s.k2.ok()) {
    s.C1 = Estimate::none("C1 needs k2 (R_z = R + k2 d): " + s.k2.note);
  } else {
    const C1Fit f = c1_at(s.k2.value);
    const double h = 0.01;
    const double dc = (c1_at(s.k2.value + h).c - c1_at(s.k2.value - h).c) / (2 * h);
    s.C1 = std::isfinite(f.c) ? Estimate::of(f.c, std::sqrt(1 / f.sum_wx2 + dc * dc * s.k2.err * s.k2.err))
                              : Estimate::none("R_z = R + k2 d is not positive for every run");
    s.C1_chi2 = f.chi2;
    s.C1_dof = static_cast<int>(wr.size()) - 1;
  }
}

// nu of the study: the weighted mean of the runs' radial-profile exponents.
void mean_nu(StudyAnalysis& s, const std::vector<const RunAnalysis*>& used) {
  double sw = 0, swn = 0;
  for (auto* r : used)
    if (r->nu.ok() && r->nu.err > 0) sw += 1 / (r->nu.err * r->nu.err), swn += r->nu.value / (r->nu.err * r->nu.err);
  s.nu = sw > 0 ? Estimate::of(swn / sw, 1 / std::sqrt(sw)) : Estimate::none("no run with a radial-profile fit");
}

// Converged once g lambda and k2 are known to analyze.g_lambda_rel_err and k2_abs_err.
void judge_convergence(StudyAnalysis& s, const AnalysisSpec& spec) {
  std::vector<std::string> short_of;
  if (!(s.g_lambda.rel_err() < spec.g_lambda_rel_err))
    short_of.push_back(s.g_lambda.ok() ? fmt::format("err g lambda {:.2g}% (want < {:.2g}%)",
                                                     100 * s.g_lambda.rel_err(), 100 * spec.g_lambda_rel_err)
                                       : "g lambda not estimated yet");
  if (!(s.k2.err < spec.k2_abs_err))
    short_of.push_back(s.k2.ok() ? fmt::format("err k2 {:.2g} (want < {:.2g})", s.k2.err, spec.k2_abs_err)
                                 : "k2 not estimated yet");
  s.converged = short_of.empty();
  for (const auto& x : short_of) s.convergence += (s.convergence.empty() ? "" : "; ") + x;
}

}  // namespace

CollapseQuality collapse_quality(const std::vector<RunAnalysis>& runs, double k2, const AnalysisSpec& spec) {
  if (runs.empty()) return {};
  return evaluate(make_collapse(flowing(runs, runs[0].dim, runs[0].d), spec), k2).q;
}

StudyAnalysis analyze_study(std::vector<RunAnalysis> runs, const AnalysisSpec& spec) {
  StudyAnalysis s;
  std::stable_sort(runs.begin(), runs.end(), [](const auto& a, const auto& b) { return a.R < b.R; });
  s.runs = std::move(runs);
  if (s.runs.empty()) {
    s.notes.push_back("no run yet");
    s.convergence = "no run yet";
    const auto none = Estimate::none("no run yet");
    s.g_lambda = s.k2 = s.lambda = s.collapse_chi2_per_dof = s.collapse_k2 = none;
    s.slope_f_z00 = s.lambda_from_slope = s.boundary_condition_pull = none;
    s.beverloo_C = s.beverloo_k = s.C1 = s.nu = none;
    return s;
  }
  s.dim = s.runs.front().dim;
  s.d = s.runs.front().d;
  s.rho = s.runs.front().rho;
  s.g = s.runs.front().g;
  s.flow_rho = s.dim == 3 ? s.rho : s.rho * 2.0 / 3.0 * s.d;
  for (auto& r : s.runs)
    if (r.dim != s.dim || std::fabs(r.d - s.d) > 1e-9 * s.d) {
      r.notes.push_back(fmt::format("left out of the study: dim {} d {} m differ from the first run's ({}, {} m)",
                                    r.dim, r.d, s.dim, s.d));
      s.notes.push_back("run " + r.run_id + " left out: another dimension or grain size");
    }
  const auto used = flowing(s.runs, s.dim, s.d);

  fit_v0_line(s, used);
  const Collapse col = make_collapse(used, spec);
  if (used.size() < 2) {
    s.collapse_chi2_per_dof = s.collapse_k2 = Estimate::none("the collapse needs two flowing runs");
  } else {
    collapse_at_k2(s, col, spec);
    collapse_by_height(s, used, spec);
    scan_collapse_k2(s, col, spec);
  }
  fit_slope_lambda(s, used, spec);
  fit_flow_laws(s, used);
  mean_nu(s, used);
  judge_convergence(s, spec);
  return s;
}

}  // namespace siloflow::analyzer
