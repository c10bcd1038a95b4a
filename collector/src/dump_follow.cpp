#include "siloflow/collector/dump_follow.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <thread>

namespace siloflow::collector {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

bool stopped(const FollowOptions& o) { return o.stop && o.stop->load(); }

bool writer_gone(const FollowOptions& o) {
  if (o.writer_done && o.writer_done()) return true;
  return o.writer_pid > 0 && ::kill(static_cast<pid_t>(o.writer_pid), 0) != 0 && errno == ESRCH;
}

bool idle_for(const FollowOptions& o, Clock::time_point since) {
  return o.idle_timeout > 0 && std::chrono::duration<double>(Clock::now() - since).count() >= o.idle_timeout;
}

void nap(const FollowOptions& o) { std::this_thread::sleep_for(std::chrono::duration<double>(o.poll_interval)); }

// The lines of a file or pipe while its writer appends: a line is given only once its
// newline is there; at the end of what is written it waits (regular file: looks again
// every poll_interval; pipe: poll(2)) until more comes or the input ends.
class FollowLines final : public LineSource {
 public:
  FollowLines(const std::string& path, const FollowOptions& o) : path_(path), o_(o) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);  // a pipe opens without a writer
    if (fd_ < 0) throw std::runtime_error(path + ": cannot open (" + std::strerror(errno) + ")");
    struct stat st {};
    pipe_ = ::fstat(fd_, &st) == 0 && S_ISFIFO(st.st_mode);
    last_ = Clock::now();
  }
  ~FollowLines() override { ::close(fd_); }
  FollowLines(const FollowLines&) = delete;
  FollowLines& operator=(const FollowLines&) = delete;

  bool line(std::string& out) override {
    for (;;) {
      if (const auto nl = buf_.find('\n', scanned_); nl != std::string::npos) {
        out.assign(buf_, 0, nl);
        buf_.erase(0, nl + 1);
        scanned_ = 0;
        return true;
      }
      scanned_ = buf_.size();
      if (scanned_ > kMaxDumpLine) throw std::runtime_error(kLineTooLong);  // --follow /dev/zero: no newline ever
      if (ended_) return false;  // a last line without its newline is left: the frame is cut off
      fill();
    }
  }

 private:
  // Reads what is there, or waits for more, or marks the end.
  void fill() {
    char chunk[1 << 16];
    const ssize_t n = ::read(fd_, chunk, sizeof chunk);
    if (n > 0) {
      buf_.append(chunk, static_cast<std::size_t>(n));
      last_ = Clock::now();
      writer_seen_ = true;
      return;
    }
    if (n < 0 && errno != EAGAIN && errno != EINTR)
      throw std::runtime_error(std::string("cannot read (") + std::strerror(errno) + ")");
    if (pipe_) {
      if (n < 0) writer_seen_ = true;  // EAGAIN: a writer holds the pipe open, nothing written yet
      const bool idle = idle_for(o_, last_);
      // the end: the writer closed the pipe, the writing process exited (another may hold it
      // open), a stop, or a writer that went silent
      if ((n == 0 && writer_seen_) || writer_gone(o_) || stopped(o_) || (writer_seen_ && idle)) {
        ended_ = true;
        return;
      }
      if (idle)
        throw std::runtime_error("no writer opened the pipe within " + std::to_string(o_.idle_timeout) +
                                 " s (--idle-timeout); is the code running and writing its dump to " + path_ + "?");
      pollfd p{fd_, POLLIN, 0};
      (void)::poll(&p, 1, static_cast<int>(o_.poll_interval * 1000));  // until data, the writer's close, or a look
      return;
    }
    // a regular file that has not grown
    if (stopped(o_) || writer_gone(o_) || idle_for(o_, last_)) {
      // the writer's last bytes may have come since the last read
      const ssize_t m = ::read(fd_, chunk, sizeof chunk);
      if (m > 0) {
        buf_.append(chunk, static_cast<std::size_t>(m));
        return;
      }
      ended_ = true;
      return;
    }
    nap(o_);
  }

  std::string path_;
  FollowOptions o_;
  int fd_ = -1;
  bool pipe_ = false, writer_seen_ = false, ended_ = false;
  std::string buf_;
  std::size_t scanned_ = 0;  // bytes of buf_ already searched for a newline
  Clock::time_point last_;
};

// One growing file or pipe.
class FollowFile final : public FrameSource {
 public:
  FollowFile(std::string path, const FollowOptions& o)
      : path_(std::move(path)), pipe_(is_pipe(path_)), reader_(path_, std::make_unique<FollowLines>(path_, o)) {}
  bool next(DumpFrame& f) override { return reader_.next(f); }
  std::string describe() const override { return path_ + (pipe_ ? " (pipe, followed)" : " (followed)"); }

 private:
  static bool is_pipe(const std::string& p) {
    struct stat st {};
    return ::stat(p.c_str(), &st) == 0 && S_ISFIFO(st.st_mode);
  }
  std::string path_;
  bool pipe_;
  DumpReader reader_;
};

// Per-frame files as they appear: DIR/PREFIX*SUFFIX, ordered by the number the '*'
// stands for. A file is read once a later one exists or the writer is gone.
class FollowPattern final : public FrameSource {
 public:
  FollowPattern(const std::string& pattern, const FollowOptions& o) : pattern_(pattern), o_(o) {
    const fs::path p(pattern);
    dir_ = p.parent_path().empty() ? fs::path(".") : p.parent_path();
    const std::string name = p.filename().string();
    const auto star = name.find('*');
    if (star == std::string::npos || name.find('*', star + 1) != std::string::npos ||
        pattern.find('*') < pattern.size() - name.size())
      throw std::invalid_argument(pattern + ": a pattern of per-frame files needs exactly one '*', in the file name");
    prefix_ = name.substr(0, star);
    suffix_ = name.substr(star + 1);
    std::error_code ec;
    if (!fs::is_directory(dir_, ec)) throw std::invalid_argument(pattern + ": no directory " + dir_.string());
    last_ = Clock::now();
  }

  bool next(DumpFrame& f) override {
    for (;;) {
      const auto files = listing();
      if (!files.empty() && (!seen_any_ || files.back().first > newest_)) {  // a new file: the writer is alive
        seen_any_ = true;
        newest_ = files.back().first;
        last_ = Clock::now();
      }
      // the first file after the last taken
      auto it = std::find_if(files.begin(), files.end(),
                             [&](const auto& e) { return !taken_any_ || e.first > last_number_; });
      const bool later_exists = it != files.end() && std::next(it) != files.end();
      const bool ended = stopped(o_) || writer_gone(o_) || idle_for(o_, last_);
      if (it != files.end() && (later_exists || ended)) {
        DumpReader r(it->second.string());
        taken_any_ = true;
        last_number_ = it->first;
        ++taken_;
        if (!r.next(f)) throw std::runtime_error(it->second.string() + ": no frame in this per-frame file");
        return true;
      }
      if (ended) return false;
      nap(o_);
    }
  }
  std::string describe() const override {
    return pattern_ + " (per-frame files, followed; " + std::to_string(taken_) + " read)";
  }

 private:
  std::vector<std::pair<std::int64_t, fs::path>> listing() const {
    std::vector<std::pair<std::int64_t, fs::path>> v;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir_, ec)) {
      const std::string n = e.path().filename().string();
      if (n.size() <= prefix_.size() + suffix_.size() || n.compare(0, prefix_.size(), prefix_) != 0 ||
          n.compare(n.size() - suffix_.size(), suffix_.size(), suffix_) != 0)
        continue;
      const std::string mid = n.substr(prefix_.size(), n.size() - prefix_.size() - suffix_.size());
      if (mid.empty() || !std::all_of(mid.begin(), mid.end(), [](char c) { return c >= '0' && c <= '9'; })) continue;
      if (mid.size() > 18) continue;
      v.emplace_back(std::stoll(mid), e.path());
    }
    std::sort(v.begin(), v.end());
    return v;
  }

  std::string pattern_;
  FollowOptions o_;
  fs::path dir_;
  std::string prefix_, suffix_;
  bool taken_any_ = false, seen_any_ = false;
  std::int64_t last_number_ = 0;  // of the last file taken
  std::int64_t newest_ = 0;       // the highest number seen
  std::int64_t taken_ = 0;
  Clock::time_point last_;  // when a new file last appeared
};

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace

DumpFiles::DumpFiles(std::vector<std::string> paths, const std::atomic<bool>* stop)
    : paths_(std::move(paths)), stop_(stop) {
  for (const auto& p : paths_)  // (a missing one is refused, naming it, when it is opened)
    if (const std::string why = not_a_dump_file(p); !why.empty()) throw std::invalid_argument(why);
}

bool DumpFiles::next(DumpFrame& f) {
  for (;;) {
    if (!reader_) {
      if (file_ >= paths_.size()) return false;
      reader_ = std::make_unique<DumpReader>(paths_[file_++]);
      reader_->stop_when(stop_);
    }
    if (reader_->next(f)) return true;
    reader_.reset();
  }
}

std::string DumpFiles::describe() const {
  return paths_.size() == 1 ? paths_.front() : std::to_string(paths_.size()) + " files";
}

std::unique_ptr<FrameSource> follow_dump(const std::string& what, const FollowOptions& o) {
  if (what.find('*') != std::string::npos) return std::make_unique<FollowPattern>(what, o);
  struct stat st {};
  if (::stat(what.c_str(), &st) != 0)
    throw std::invalid_argument(what +
                                ": no such file (to follow per-frame files give a quoted pattern, 'dump.*.txt')");
  if (S_ISDIR(st.st_mode))
    throw std::invalid_argument(what + " is a directory: give its per-frame files as a quoted pattern, '" + what +
                                "/dump.*.txt'");
  if (ends_with(what, ".gz"))
    throw std::invalid_argument(what +
                                ": a gzip dump cannot be followed while it is written; follow per-frame .gz "
                                "files with a pattern ('dump.*.gz'), or import it once it is finished");
  return std::make_unique<FollowFile>(what, o);
}

}  // namespace siloflow::collector
