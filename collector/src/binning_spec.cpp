#include "siloflow/collector/binning_spec.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace siloflow::collector {
namespace {
[[noreturn]] void bad(const char* key, double v, const char* rule) {
  std::ostringstream s;
  s << "binning." << key << " = " << v << ": " << rule;
  throw std::invalid_argument(s.str());
}
}  // namespace

void validate(const BinningSpec& s) {
  // below 0.01 d no silo's grid fits (1e-4 d was taken at start, then refused at every run_start)
  if (!(s.spacing_d >= 0.01 && s.spacing_d <= 10)) bad("spacing_d", s.spacing_d, "must be in [0.01, 10] (diameters)");
  if (!(s.r_window_d > 0 && s.r_window_d <= 20)) bad("r_window_d", s.r_window_d, "must be in (0, 20]");
  if (!(s.z_window_d >= 0 && s.z_window_d <= 20)) bad("z_window_d", s.z_window_d, "must be 0 (paper) or in (0, 20]");
  if (!(s.r_max_d >= 0)) bad("r_max_d", s.r_max_d, "must be >= 0 (0 = the silo radius)");
  if (!std::isfinite(s.z_min_d)) bad("z_min_d", s.z_min_d, "must be finite");
  if (!(s.z_max_d == 0 || s.z_max_d > s.z_min_d)) bad("z_max_d", s.z_max_d, "must be 0 (auto) or above z_min_d");
  if (s.kernel != "box" && s.kernel != "lucy" && s.kernel != "gaussian")
    throw std::invalid_argument("binning.kernel = " + s.kernel + ": must be one of box, lucy, gaussian");
  if (!(s.kernel_width_d > 0 && s.kernel_width_d <= 20)) bad("kernel_width_d", s.kernel_width_d, "must be in (0, 20]");
  if (s.batches < 2 || s.batches > 1024) bad("batches", s.batches, "must be in [2, 1024]");
  if (!std::isfinite(s.transient_time)) bad("transient_time", s.transient_time, "must be finite (< 0 = automatic)");
  if (!(s.min_batch_time >= 0 && s.min_batch_time < 1e6))
    bad("min_batch_time", s.min_batch_time, "must be >= 0 (0 = one snapshot)");
  if (!(s.end_time >= 0 && std::isfinite(s.end_time))) bad("end_time", s.end_time, "must be >= 0 (0 = no end)");
  if (s.end_time > 0 && s.transient_time >= 0 && s.end_time <= s.transient_time)
    bad("end_time", s.end_time, "must be above binning.transient_time (or 0 = no end)");
  if (s.transient_window < 2 || s.transient_window > 10000)
    bad("transient_window", s.transient_window, "must be in [2, 10000]");
  if (s.field_every < 1) bad("field_every", s.field_every, "must be >= 1");
}

}  // namespace siloflow::collector
