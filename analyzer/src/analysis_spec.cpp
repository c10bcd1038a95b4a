#include "siloflow/analyzer/analysis_spec.hpp"

#include <fmt/format.h>

#include <stdexcept>
#include <string>

namespace siloflow::analyzer {
namespace {

void require(bool ok, const char* key, double v, const char* what) {
  if (!ok) throw std::invalid_argument(fmt::format("analyze.{} = {}: must be {}", key, v, what));
}

}  // namespace

void validate(const AnalysisSpec& s) {
  require(s.derivative_window > 0 && s.derivative_window <= 10, "derivative_window", s.derivative_window,
          "in (0, 10] (window length / R)");
  require(s.derivative_degree >= 1 && s.derivative_degree <= 3, "derivative_degree", s.derivative_degree, "1, 2 or 3");
  require(s.aeff_r_max > 0, "aeff_r_max", s.aeff_r_max, "> 0 (/ R)");
  require(s.nu_x_max > 0 && s.nu_x_max < 1, "nu_x_max", s.nu_x_max, "in (0, 1) (r / R_r)");
  require(s.collapse_r_max > 0, "collapse_r_max", s.collapse_r_max, "> 0 (r / R_r)");
  require(s.collapse_z_max > 0, "collapse_z_max", s.collapse_z_max, "> 0 (z / R_z)");
  require(s.collapse_degree_r >= 0 && s.collapse_degree_r <= 8, "collapse_degree_r", s.collapse_degree_r, "0 .. 8");
  require(s.collapse_degree_z >= 1 && s.collapse_degree_z <= 8, "collapse_degree_z", s.collapse_degree_z, "1 .. 8");
  require(s.k2_scan_step > 0, "k2_scan_step", s.k2_scan_step, "> 0");
  require(s.k2_scan_max > s.k2_scan_min + 2 * s.k2_scan_step, "k2_scan_max", s.k2_scan_max,
          "above k2_scan_min by at least two steps");
  require(s.v0_rel_err > 0, "v0_rel_err", s.v0_rel_err, "> 0");
  require(s.W_rel_err > 0, "W_rel_err", s.W_rel_err, "> 0");
  require(s.min_batches >= 2, "min_batches", static_cast<double>(s.min_batches), ">= 2");
  require(s.min_snapshots >= 2, "min_snapshots", static_cast<double>(s.min_snapshots), ">= 2");
  require(s.g_lambda_rel_err > 0, "g_lambda_rel_err", s.g_lambda_rel_err, "> 0");
  require(s.k2_abs_err > 0, "k2_abs_err", s.k2_abs_err, "> 0");
}

}  // namespace siloflow::analyzer
