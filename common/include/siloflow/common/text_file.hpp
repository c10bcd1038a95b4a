#pragma once
// Reads a whole text file named by a command-line option; the error names both. Only a
// regular file of at most kMaxTextFileBytes is read: a directory opens as an empty stream
// (it would read as no settings), a pipe blocks until a writer comes, and a device such
// as /dev/zero never ends.
#include <sys/stat.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace siloflow::common {

inline constexpr std::uintmax_t kMaxTextFileBytes = 64u << 20;

inline std::string read_text_file(const std::string& path, const std::string& option = "--config") {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) throw std::runtime_error(option + " " + path + ": is a directory, not a file");
    if (!S_ISREG(st.st_mode) && path != "/dev/null")  // (/dev/null: no settings, on purpose)
      throw std::runtime_error(option + " " + path + ": not a regular file (a pipe, socket or device): give a file");
    if (static_cast<std::uintmax_t>(st.st_size) > kMaxTextFileBytes)
      throw std::runtime_error(option + " " + path + ": " + std::to_string(st.st_size >> 20) +
                               " MB, more than a text file of settings can be (at most 64 MB)");
  }
  std::ifstream in(path);
  if (!in) throw std::runtime_error(option + " " + path + ": cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace siloflow::common
