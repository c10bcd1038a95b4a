#pragma once
// Option checks with short messages: CLI11's PositiveNumber and NonNegativeNumber accept
// nan and print their range with the largest double written out (310 digits).
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdlib>
#include <string>

namespace siloflow::app {

namespace check_detail {
inline CLI::Validator number_check(bool (*ok)(double), const char* rule) {
  return CLI::Validator(
      [ok, rule](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (end == text.c_str()) return "";  // not a number: CLI11's conversion says so
        return ok(v) ? std::string() : "value " + text + " " + rule;
      },
      rule);
}
}  // namespace check_detail

// A finite number > 0.
inline const CLI::Validator kPositive =
    check_detail::number_check([](double v) { return std::isfinite(v) && v > 0; }, "must be a finite number > 0");
// A finite number >= 0.
inline const CLI::Validator kNonNegative =
    check_detail::number_check([](double v) { return std::isfinite(v) && v >= 0; }, "must be a finite number >= 0");

}  // namespace siloflow::app
