#pragma once
// Reads a whole text file named by a command-line option; the error names both.
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace siloflow::common {

inline std::string read_text_file(const std::string& path, const std::string& option = "--config") {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(option + " " + path + ": cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace siloflow::common
