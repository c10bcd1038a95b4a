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

}  // namespace siloflow::common
