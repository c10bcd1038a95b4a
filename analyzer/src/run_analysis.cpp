#include "siloflow/analyzer/run_analysis.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "siloflow/analyzer/fit.hpp"

namespace siloflow::analyzer {
namespace {

bool valid_bin(const proto::Fields& f, int b) {
  return std::isfinite(f.vz_mean[b]) && std::isfinite(f.vz_sem[b]) && f.vz_sem[b] > 0;
}

struct LocalFit {
  double c0 = 0, c1 = 0, v00 = 0, v01 = 0, v11 = 0;
};

// The local polynomial along column ir at height z0 (see the header).
std::optional<LocalFit> column_fit(const RunAnalysis& a, int ir, double z0, double w, int degree) {
  const auto& f = a.fields;
  const int nr = static_cast<int>(f.r.size()), nz = static_cast<int>(f.z.size());
  const double eps = 1e-9 * a.d;
  const double z_floor = f.z[a.k0], z_top = f.z[nz - 1];
  double lo = std::max(z_floor, z0 - 0.5 * w);
  double hi = lo + w;
  if (hi > z_top) {
    hi = z_top;
    lo = std::max(z_floor, hi - w);
  }
  std::vector<int> bins;
  for (int k = a.k0; k < nz; ++k)
    if (f.z[k] >= lo - eps && f.z[k] <= hi + eps && valid_bin(f, k * nr + ir)) bins.push_back(k * nr + ir);
  const int n = static_cast<int>(bins.size());
  if (n < degree + 2) return std::nullopt;
  Eigen::VectorXd t(n), y(n);
  Eigen::MatrixXd S(n, n);
  for (int i = 0; i < n; ++i) {
    t(i) = f.z[bins[i] / nr] - z0;
    y(i) = f.vz_mean[bins[i]];
    for (int j = 0; j <= i; ++j) S(i, j) = S(j, i) = a.error_model.bin_cov(bins[i], bins[j]);
  }
  const auto fit = polynomial_fit(t, y, S, degree);
  if (!fit) return std::nullopt;
  return LocalFit{fit->beta(0), fit->beta(1), fit->cov(0, 0), fit->cov(0, 1), fit->cov(1, 1)};
}

double grain_mass(double rho, double d) { return rho * std::numbers::pi * d * d * d / 6.0; }

// Cross-section of the r window of a tile: annulus area (3D) or slot width (2D).
double tile_measure(int dim, double rc, double h) {
  const double a = std::max(rc - h, 0.0), b = rc + h;
  return dim == 3 ? std::numbers::pi * (b * b - a * a) : 2.0 * (b - a);
}

}  // namespace

std::optional<Linearized> RunAnalysis::f_bin(int b) const {
  if (!flowing || b < 0 || b >= static_cast<int>(fields.bins()) || !valid_bin(fields, b)) return std::nullopt;
  const int b00 = k0 * static_cast<int>(fields.r.size());
  const double v = fields.vz_mean[b], u = v0.value;
  if (b == b00) return Linearized{1.0, {}};
  return Linearized{v / u, {{b, 1.0 / u}, {b00, -v / (u * u)}}};
}

namespace {

// The run's parameters and counters as the fields carry them; every per-bin field NaN.
void take_run(RunAnalysis& a, const proto::FieldUpdate& u) {
  const auto& F = u.fields;
  a.run_id = u.run.run_id.empty() ? F.run_id : u.run.run_id;
  a.dim = u.run.dim;
  a.d = u.run.d;
  a.R = u.run.aperture_radius;
  a.R_r = a.R - 0.5 * a.d;
  a.H = u.run.silo_radius;
  a.rho = u.run.density;
  a.g = u.run.gravity;
  a.snapshots = F.snapshots_total;
  a.snapshots_used = F.snapshots_used;
  a.batches = F.batches;
  a.averaged_time = F.averaged_time;
  a.transient_end = F.transient_end;
  a.ended = u.run_ended;
  a.fields = F;
  const std::size_t nb = F.bins();
  a.f.assign(nb, kNaN);
  a.f_err.assign(nb, kNaN);
  a.a_eff.assign(nb, kNaN);
  a.a_eff_err.assign(nb, kNaN);
}

// W from the crossings (the collector's).
Estimate flow_rate_from_crossings(const proto::Fields& F) {
  if (F.snapshots_used == 0)
    return Estimate::none(F.transient_done ? "no snapshot averaged yet" : "the start-up transient is not over yet");
  if (F.crossed == 0) return Estimate{0.0, kNaN, "no grain crossed the aperture in the averaged time: no flow"};
  return Estimate{F.W, std::isfinite(F.W_err) ? F.W_err : kNaN,
                  std::isfinite(F.W_err) ? "" : "fewer than two complete batches: no error yet"};
}

// v_z(0,0): the mean of the bin at the aperture centre.
Estimate aperture_velocity(const proto::Fields& F, int b00, const Estimate& W) {
  if (F.snapshots_used == 0) return Estimate::none(W.note);
  if (!std::isfinite(F.vz_mean[b00])) return Estimate::none("no grain was ever in the bin at the aperture centre");
  if (!std::isfinite(F.vz_sem[b00]))
    return Estimate{F.vz_mean[b00], kNaN, "fewer than two complete batches: no error yet"};
  return Estimate::of(F.vz_mean[b00], F.vz_sem[b00]);
}

// f = v_z / v_z(0,0) in every bin, with its error through the error model.
void scaled_field(RunAnalysis& a) {
  for (std::size_t b = 0; b < a.fields.bins(); ++b)
    if (auto v = a.f_bin(static_cast<int>(b))) {
      a.f[b] = v->value;
      a.f_err[b] = std::sqrt(std::max(0.0, a.cov(v->form, v->form)));
    }
}

// a_eff = v_z dv_z/dz from the local polynomial of each column, and dv_z/dz and
// a_eff/g at the aperture centre.
void effective_acceleration(RunAnalysis& a, const AnalysisSpec& spec) {
  const auto& F = a.fields;
  const int nr = static_cast<int>(F.r.size()), nz = static_cast<int>(F.z.size());
  const double w = spec.derivative_window * a.R;
  for (int ir = 0; ir < nr && F.r[ir] <= spec.aeff_r_max * a.R + 1e-9 * a.d; ++ir)
    for (int k = a.k0; k < nz; ++k) {
      const auto lf = column_fit(a, ir, F.z[k], w, spec.derivative_degree);
      if (!lf) continue;
      const int b = k * nr + ir;
      a.a_eff[b] = lf->c0 * lf->c1;
      a.a_eff_err[b] = std::sqrt(
          std::max(0.0, lf->c1 * lf->c1 * lf->v00 + lf->c0 * lf->c0 * lf->v11 + 2 * lf->c0 * lf->c1 * lf->v01));
      if (ir == 0 && k == a.k0) {
        a.dvdz00 = Estimate::of(lf->c1, std::sqrt(lf->v11));
        a.a_eff00_over_g = Estimate::of(a.a_eff[b] / a.g, a.a_eff_err[b] / a.g);
      }
    }
  if (!a.a_eff00_over_g.ok()) {
    a.a_eff00_over_g = a.dvdz00 = Estimate::none(fmt::format(
        "too few bins with data in the window 0 <= z <= {:.3g} d above the aperture centre for a degree-{} fit",
        w / a.d, spec.derivative_degree));
    a.notes.push_back(a.a_eff00_over_g.note);
  }
}

// W from the aperture row: the density times v_z times the mean grain mass (W_profile)
// and the mass flux (W_flux), integrated over the tiles of the aperture.
void flow_rate_from_profile(RunAnalysis& a) {
  const auto& F = a.fields;
  const int nr = static_cast<int>(F.r.size());
  const double hr = F.r_half, dr = nr > 1 ? F.r[1] - F.r[0] : 2 * hr;
  const int stride = static_cast<int>(std::lround(2 * hr / dr));
  // the mean mass of a grain: that of the grains that crossed (W / W_grains), exact for
  // polydisperse grains (whose mean mass is (1 + p^2) times the nominal one); the nominal
  // mass of diameter d before any crossing
  const double m = F.W > 0 && F.W_grains > 0 ? F.W / F.W_grains : grain_mass(a.rho, a.d);
  if (F.kernel != "box" || stride < 1 || std::fabs(stride * dr - 2 * hr) > 1e-6 * a.d) {
    a.W_profile = a.W_flux = Estimate::none(
        "the r windows do not tile the aperture (box windows whose width is a multiple of the spacing needed)");
    return;
  }
  double W1 = 0, v1 = 0, W2 = 0, v2 = 0;
  LinearForm vform;  // the v_z part, through the error model (the common mode adds coherently)
  bool err_ok = true;
  for (int i = 0; i < nr && F.r[i] - hr < a.R; i += stride) {
    const int b = a.k0 * nr + i;
    const double A = tile_measure(a.dim, F.r[i], hr);
    const double n = F.density_mean[b], sn = F.density_sem[b];
    const double v = std::isfinite(F.vz_mean[b]) ? F.vz_mean[b] : 0.0;
    const double sv = std::isfinite(F.vz_sem[b]) ? F.vz_sem[b] : (n > 0 ? kNaN : 0.0);
    W1 += m * n * v * A;
    v1 += m * m * A * A * v * v * sn * sn;
    if (std::isfinite(F.vz_mean[b]) && n > 0) vform.emplace_back(b, m * n * A);
    W2 += F.flux_mean[b] * A;
    v2 += F.flux_sem[b] * F.flux_sem[b] * A * A;
    err_ok = err_ok && std::isfinite(sn) && std::isfinite(sv) && std::isfinite(F.flux_sem[b]);
  }
  v1 += a.error_model.var(vform);
  // W is positive downwards (grains leaving): v_z < 0 there
  a.W_profile = Estimate{-W1, err_ok ? std::sqrt(v1) : kNaN, err_ok ? "" : "an aperture bin has no error yet"};
  a.W_flux = Estimate{-W2, err_ok ? std::sqrt(v2) : kNaN, a.W_profile.note};
}

// nu of the radial profile f(r, 0) = (1 - (r/R_r)^2)^nu: ln f against ln(1 - x^2).
Estimate radial_exponent(const RunAnalysis& a, const AnalysisSpec& spec) {
  const auto& F = a.fields;
  const int nr = static_cast<int>(F.r.size());
  std::vector<Linearized> pts;
  std::vector<double> X;
  for (int i = 1; i < nr; ++i) {
    const double x = F.r[i] / a.R_r;
    if (x > spec.nu_x_max + 1e-12) break;
    auto v = a.f_bin(a.k0 * nr + i);
    if (!v || !(v->value > 0)) continue;
    for (auto& [b, c] : v->form) c /= v->value;  // d ln f = df / f
    v->value = std::log(v->value);
    pts.push_back(std::move(*v));
    X.push_back(std::log(1 - x * x));
  }
  const int n = static_cast<int>(pts.size());
  std::optional<LinearFit> fit;
  if (n >= 2) {
    Eigen::MatrixXd Xm(n, 1), S(n, n);
    Eigen::VectorXd y(n);
    for (int i = 0; i < n; ++i) {
      Xm(i, 0) = X[i];
      y(i) = pts[i].value;
      for (int j = 0; j <= i; ++j) S(i, j) = S(j, i) = a.cov(pts[i].form, pts[j].form);
    }
    fit = weighted_fit(Xm, y, S);
  }
  return fit ? Estimate::of(fit->beta(0), std::sqrt(fit->cov(0, 0)))
             : Estimate::none(fmt::format("fewer than two bins with data at 0 < r/R_r <= {}", spec.nu_x_max));
}

// Whether the run's estimates reached the precision asked for, and what is short.
void run_convergence(RunAnalysis& a, const AnalysisSpec& spec) {
  std::vector<std::string> short_of;
  if (!(a.v0.rel_err() < spec.v0_rel_err))
    short_of.push_back(
        fmt::format("err v_z(0,0) {:.2g}% (want < {:.2g}%)", 100 * a.v0.rel_err(), 100 * spec.v0_rel_err));
  if (!(a.W.rel_err() < spec.W_rel_err))
    short_of.push_back(a.W.has_err()
                           ? fmt::format("err W {:.2g}% (want < {:.2g}%)", 100 * a.W.rel_err(), 100 * spec.W_rel_err)
                           : std::string("no error of W yet"));
  if (a.snapshots_used < spec.min_snapshots)
    short_of.push_back(fmt::format("{} snapshots averaged (want >= {})", a.snapshots_used, spec.min_snapshots));
  if (a.batches < spec.min_batches)
    short_of.push_back(fmt::format("{} batches (want >= {})", a.batches, spec.min_batches));
  a.converged = short_of.empty();
  for (const auto& s : short_of) a.convergence += (a.convergence.empty() ? "" : "; ") + s;
}

}  // namespace

RunAnalysis analyze_run(const proto::FieldUpdate& u, const AnalysisSpec& spec) {
  RunAnalysis a;
  take_run(a, u);
  const auto& F = a.fields;
  a.W = flow_rate_from_crossings(F);
  const int b00 = proto::aperture_centre_bin(F.r, F.z);
  if (b00 < 0) {
    a.v0 = Estimate::none("the grid has no bin at r = 0, z = 0 (binning.z_min_d must be a multiple of spacing_d <= 0)");
    a.notes.push_back(a.v0.note);
    a.convergence = a.v0.note;
    return a;
  }
  a.k0 = b00 / static_cast<int>(F.r.size());
  a.error_model = BinCovariance(F, b00);
  a.v0 = aperture_velocity(F, b00, a.W);
  a.flowing = a.v0.ok() && a.v0.has_err() && a.v0.value < -3.0 * a.v0.err;
  if (!a.flowing) {
    const std::string why =
        !a.v0.ok() || !a.v0.has_err()
            ? "v_z(0,0) is not known with an error yet"
            : fmt::format("v_z(0,0) = {:.3g} +- {:.2g} m/s is not clearly below zero: no flow", a.v0.value, a.v0.err);
    a.notes.push_back(why + "; the scaled field, a_eff, nu and the flow-rate integral are not estimated");
    a.convergence = why;
    a.a_eff00_over_g = a.dvdz00 = a.nu = Estimate::none(why);
    a.W_profile = a.W_flux = Estimate::none(why);
    return a;
  }
  scaled_field(a);
  effective_acceleration(a, spec);
  flow_rate_from_profile(a);
  a.nu = radial_exponent(a, spec);
  run_convergence(a, spec);
  return a;
}

}  // namespace siloflow::analyzer
