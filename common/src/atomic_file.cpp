#include "siloflow/common/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <system_error>

namespace siloflow::common {

void sync_to_disk(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw std::system_error(errno, std::generic_category(), path.string() + ": cannot reopen to flush it");
  const int status = ::fsync(fd);
  const int saved = errno;
  ::close(fd);
  if (status != 0) throw std::system_error(saved, std::generic_category(), path.string() + ": cannot flush to disk");
}

void replace_atomically(const std::filesystem::path& path, const std::function<void(const std::string& tmp)>& write,
                        std::string_view suffix) {
  const std::string tmp = path.string() + std::string(suffix);
  try {
    write(tmp);
    sync_to_disk(tmp);
    if (::rename(tmp.c_str(), path.c_str()) != 0)
      throw std::system_error(errno, std::generic_category(), path.string() + ": cannot rename " + tmp + " over it");
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
}

void write_text_atomically(const std::filesystem::path& path, std::string_view text) {
  replace_atomically(path, [&](const std::string& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw std::runtime_error(tmp + ": cannot write (" + std::strerror(errno) + ")");
    bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fflush(f) == 0;
    int err = errno;
    if (std::fclose(f) != 0 && ok) {
      ok = false;
      err = errno;
    }
    if (!ok) throw std::runtime_error(tmp + ": write failed (" + std::strerror(err) + ")");
  });
}

std::string cannot_make_files_in(const std::filesystem::path& dir) {
  const std::filesystem::path probe = dir / (".siloflow-probe-" + std::to_string(::getpid()));
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) return std::strerror(errno);
  ::close(fd);
  ::unlink(probe.c_str());
  return "";
}

void ensure_output_dir(const std::filesystem::path& dir, const std::string& option) {
  std::error_code ec;
  if (std::filesystem::exists(dir, ec) && !std::filesystem::is_directory(dir, ec))
    throw std::invalid_argument(option + " " + dir.string() + ": exists and is not a directory");
  std::filesystem::create_directories(dir, ec);
  if (ec)
    throw std::invalid_argument(option + " " + dir.string() + ": cannot create the directory (" + ec.message() + ")");
  const std::string why = cannot_make_files_in(dir);
  if (!why.empty()) throw std::invalid_argument(option + " " + dir.string() + ": cannot write there (" + why + ")");
}

}  // namespace siloflow::common
