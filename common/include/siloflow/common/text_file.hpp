#pragma once
// Reads a whole text file named by a command-line option; the error names both.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace siloflow::common {

inline std::string read_text_file(const std::string& path, const std::string& option = "--config") {
  std::error_code ec;
  // a directory opens as an empty stream on Linux: refused, or it would read as no settings
  if (std::filesystem::is_directory(path, ec))
    throw std::runtime_error(option + " " + path + ": is a directory, not a file");
  std::ifstream in(path);
  if (!in) throw std::runtime_error(option + " " + path + ": cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace siloflow::common
