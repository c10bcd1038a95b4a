#pragma once
// Estimate: a value with its standard error, or the reason it cannot be given.
// Reports print `note` instead of a number whenever `value` is not finite, so a
// degenerate input (one radius, an empty bin, a run with no flow) reads as a
// sentence, never as NaN.
#include <cmath>
#include <limits>
#include <string>

namespace siloflow::analyzer {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Estimate {
  double value = kNaN;
  double err = kNaN;
  std::string note;  // why there is no value (or a caveat about it)

  bool ok() const { return std::isfinite(value); }
  bool has_err() const { return std::isfinite(err); }
  double rel_err() const { return ok() && has_err() && value != 0 ? std::fabs(err / value) : kNaN; }
  static Estimate of(double v, double e) { return {v, e, {}}; }
  static Estimate none(std::string why) { return {kNaN, kNaN, std::move(why)}; }
};

}  // namespace siloflow::analyzer
