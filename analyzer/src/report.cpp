#include "siloflow/analyzer/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "siloflow/common/atomic_file.hpp"

namespace siloflow::analyzer {
namespace {

using nlohmann::json;

json num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
// six significant digits: the fields file stays small and is read by plots only
json num6(double v) { return std::isfinite(v) ? json(std::stod(fmt::format("{:.6g}", v))) : json(nullptr); }

// key and key_err; a note for `notes` when there is no value
void put(json& j, json& notes, const std::string& key, const Estimate& e, bool with_err = true) {
  j[key] = num(e.value);
  if (with_err) j[key + "_err"] = num(e.err);
  if (!e.note.empty()) notes.push_back(key + ": " + e.note);
}

json unique(const json& lines) {
  json out = json::array();
  for (const auto& n : lines)
    if (std::find(out.begin(), out.end(), n) == out.end()) out.push_back(n);
  return out;
}

std::string now_utc() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

}  // namespace

// Long (~90 lines) on purpose: one key per line, in the order of docs/report.md.
json report_json(const StudyAnalysis& s, const AnalysisSpec& spec, const ReportMeta& meta) {
  json j;
  json notes = json::array();
  for (const auto& n : s.notes) notes.push_back(n);
  j["siloflow_report_version"] = kReportVersion;
  j["generated"] = now_utc();
  j["source"] = meta.source;
  j["code_version"] = meta.code_version;
  j["dim"] = s.dim;
  j["d"] = num(s.d);
  j["rho"] = num(s.rho);
  j["g"] = num(s.g);
  j["flow_rho"] = num(s.flow_rho);
  json runs = json::array();
  for (const auto& r : s.runs) {
    json o;
    json rn = json::array();
    for (const auto& n : r.notes) rn.push_back(n);
    o["run_id"] = r.run_id;
    o["R"] = num(r.R);
    o["R_over_d"] = num(r.d > 0 ? r.R / r.d : NAN);
    o["R_r"] = num(r.R_r);
    o["R_z"] = num(s.k2.ok() ? r.R + s.k2.value * r.d : NAN);
    o["H"] = num(r.H);
    o["snapshots"] = r.snapshots;
    o["snapshots_used"] = r.snapshots_used;
    o["batches"] = r.batches;
    o["averaged_time"] = num(r.averaged_time);
    o["discharge_time"] = num(r.transient_end + r.averaged_time);  // of the last snapshot used
    o["ended"] = r.ended;
    o["flowing"] = r.flowing;
    put(o, rn, "v0", r.v0);
    put(o, rn, "W", r.W);
    put(o, rn, "W_profile", r.W_profile);
    put(o, rn, "W_flux", r.W_flux);
    put(o, rn, "a_eff00_over_g", r.a_eff00_over_g);
    put(o, rn, "dvz_dz00", r.dvdz00);
    put(o, rn, "nu", r.nu);
    o["converged"] = r.converged;
    o["convergence"] = r.converged ? "converged" : r.convergence;
    o["notes"] = unique(rn);  // an estimate's note may repeat a run note
    runs.push_back(o);
  }
  j["runs"] = runs;
  put(j, notes, "g_lambda", s.g_lambda);
  put(j, notes, "k2", s.k2);
  j["cov_g_lambda_k2"] = num(s.cov_g_lambda_k2);
  put(j, notes, "lambda", s.lambda);
  j["fit_chi2_per_dof"] = num(s.fit_dof > 0 ? s.fit_chi2 / s.fit_dof : NAN);
  j["fit_dof"] = s.fit_dof;
  j["fit_chi2_per_dof_expected"] = num(s.fit_chi2_expected);
  put(j, notes, "collapse_chi2_per_dof", s.collapse_chi2_per_dof, false);
  j["collapse_dof"] = s.collapse_dof;
  j["collapse_by_height"] = json::array();
  for (const auto& h : s.collapse_by_height)
    j["collapse_by_height"].push_back({{"z_max_R", h.z_max_R}, {"chi2_per_dof", h.chi2_per_dof}, {"dof", h.dof}});
  put(j, notes, "collapse_k2", s.collapse_k2);
  if (s.scan_k2.empty()) {
    j["collapse_k2_scan"] = nullptr;
  } else {
    json k = json::array(), q = json::array();
    for (std::size_t i = 0; i < s.scan_k2.size(); ++i)
      k.push_back(num6(s.scan_k2[i])), q.push_back(num6(s.scan_chi2_per_dof[i]));
    j["collapse_k2_scan"] = {{"k2", k}, {"chi2_per_dof", q}};
  }
  put(j, notes, "slope_f_z00", s.slope_f_z00);
  put(j, notes, "lambda_from_slope", s.lambda_from_slope);
  put(j, notes, "boundary_condition_pull", s.boundary_condition_pull, false);
  put(j, notes, "beverloo_C", s.beverloo_C);
  put(j, notes, "beverloo_k", s.beverloo_k);
  j["beverloo_chi2_per_dof"] = num(s.beverloo_dof > 0 ? s.beverloo_chi2 / s.beverloo_dof : NAN);
  put(j, notes, "C1", s.C1);
  j["C1_chi2_per_dof"] = num(s.C1_dof > 0 ? s.C1_chi2 / s.C1_dof : NAN);
  put(j, notes, "nu", s.nu);
  j["converged"] = s.converged;
  j["convergence"] = s.converged ? "converged" : s.convergence;
  j["notes"] = unique(notes);
  j["settings"] = {{"derivative_window", spec.derivative_window},
                   {"derivative_degree", spec.derivative_degree},
                   {"nu_x_max", spec.nu_x_max},
                   {"collapse_r_max", spec.collapse_r_max},
                   {"collapse_z_max", spec.collapse_z_max},
                   {"collapse_degree_r", spec.collapse_degree_r},
                   {"collapse_degree_z", spec.collapse_degree_z},
                   {"k2_scan", {spec.k2_scan_min, spec.k2_scan_max, spec.k2_scan_step}},
                   {"v0_rel_err", spec.v0_rel_err},
                   {"W_rel_err", spec.W_rel_err},
                   {"min_batches", spec.min_batches},
                   {"min_snapshots", spec.min_snapshots},
                   {"g_lambda_rel_err", spec.g_lambda_rel_err},
                   {"k2_abs_err", spec.k2_abs_err}};
  return j;
}

json fields_json(const StudyAnalysis& s) {
  json j;
  j["dim"] = s.dim;
  j["d"] = num(s.d);
  j["g"] = num(s.g);
  j["k2_used"] = num(s.k2.value);
  json runs = json::array();
  for (const auto& r : s.runs) {
    const auto& F = r.fields;
    const int nr = static_cast<int>(F.r.size()), nz = static_cast<int>(F.z.size());
    const double Rz = r.R + (s.k2.ok() ? s.k2.value : 0.0) * r.d;
    int mr = 0, mz = 0;
    while (mr < nr && F.r[mr] <= 2.5 * r.R + 1e-9 * r.d) ++mr;
    while (mz < nz && F.z[mz] <= 3 * Rz + 1e-9 * r.d) ++mz;
    json o;
    o["run_id"] = r.run_id;
    o["R"] = num(r.R);
    o["R_r"] = num(r.R_r);
    o["R_z"] = num(Rz);
    o["v0"] = num(r.v0.value);
    json rr = json::array(), zz = json::array();
    for (int i = 0; i < mr; ++i) rr.push_back(num6(F.r[i]));
    for (int k = 0; k < mz; ++k) zz.push_back(num6(F.z[k]));
    o["r"] = rr;
    o["z"] = zz;
    auto grid = [&](const std::vector<double>& v) {
      json g = json::array();
      for (int k = 0; k < mz; ++k) {
        json row = json::array();
        for (int i = 0; i < mr; ++i) row.push_back(v.empty() ? json(nullptr) : num6(v[k * nr + i]));
        g.push_back(row);
      }
      return g;
    };
    o["vz"] = grid(F.vz_mean);
    o["vz_err"] = grid(F.vz_sem);
    o["f"] = grid(r.f);
    o["f_err"] = grid(r.f_err);
    o["a_eff"] = grid(r.a_eff);
    o["a_eff_err"] = grid(r.a_eff_err);
    runs.push_back(o);
  }
  j["runs"] = runs;
  return j;
}

void write_report(const std::string& dir, const StudyAnalysis& s, const AnalysisSpec& spec, const ReportMeta& meta) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw std::runtime_error(fmt::format("{}: cannot create the output directory ({})", dir, ec.message()));
  const std::filesystem::path d(dir);
  common::write_text_atomically(d / "report.json", report_json(s, spec, meta).dump(2) + "\n");
  common::write_text_atomically(d / "fields.json", fields_json(s).dump() + "\n");
}

}  // namespace siloflow::analyzer
