#pragma once
// Reading the analyzer's JSON outputs in the integration tests.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

namespace siloflow::test {

inline nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  return nlohmann::json::parse(in);
}

// Every number in the report is finite (JSON has no NaN: a missing value is null).
inline void expect_no_nan(const nlohmann::json& j, const std::string& where) {
  if (j.is_number()) { EXPECT_TRUE(std::isfinite(j.get<double>())) << where; }
  if (j.is_object())
    for (auto it = j.begin(); it != j.end(); ++it) expect_no_nan(*it, where + "." + it.key());
  if (j.is_array())
    for (std::size_t i = 0; i < j.size(); ++i) expect_no_nan(j[i], where + "[" + std::to_string(i) + "]");
}

}  // namespace siloflow::test
