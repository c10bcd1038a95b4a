#pragma once
// A stage started by `siloflow study`: this same binary (or `exe`) with a
// subcommand, its output in a log file, in its own process group (so a Ctrl-C on
// the terminal reaches only the supervisor, which stops the stages in order; if
// the supervisor dies, each stage gets SIGINT).
// The integration tests start their processes with it too.
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace siloflow::study {

class ChildProcess {
 public:
  // `cwd`: the directory it runs in (empty: this one's).
  ChildProcess(std::vector<std::string> args, std::string log_path, std::string exe = {}, std::string cwd = {})
      : log_(std::move(log_path)) {
    // This binary is executed as /proc/self/exe, which the forked child shares with its parent: the very file
    // the supervisor runs, even if the path was since rebuilt or replaced (every stage of a study runs the
    // same code; a relink in progress cannot hand a child a half-written file). argv[0] keeps the path.
    const bool self = exe.empty();
    if (self) {
      std::error_code ec;
      exe = std::filesystem::read_symlink("/proc/self/exe", ec).string();
      if (ec) throw std::runtime_error("cannot find this executable (/proc/self/exe): " + ec.message());
    }
    const std::string image = self ? std::string("/proc/self/exe") : exe;
    args.insert(args.begin(), exe);
    std::vector<char*> argv;  // built before fork: the child of a threaded process only calls what is async-signal-safe
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const pid_t parent = ::getpid();
    // Until it execs, the child runs this process's handlers: a stop signal caught there (the supervisor's
    // flag) would be lost, and the stage asked to stop the moment it started would run on. So the stop
    // signals are held across the fork; the child puts their default actions back before taking them, so one
    // sent in that window ends it, or, once it runs the new program, reaches that program's handler.
    sigset_t stops, before;
    ::sigemptyset(&stops);
    for (int sig : {SIGINT, SIGTERM, SIGHUP}) ::sigaddset(&stops, sig);
    ::pthread_sigmask(SIG_BLOCK, &stops, &before);
    pid_ = ::fork();
    if (pid_ != 0) ::pthread_sigmask(SIG_SETMASK, &before, nullptr);
    if (pid_ < 0) throw std::runtime_error(std::string("fork failed: ") + std::strerror(errno));
    if (pid_ == 0) {
      for (int sig : {SIGINT, SIGTERM, SIGHUP}) ::signal(sig, SIG_DFL);
      ::pthread_sigmask(SIG_SETMASK, &before, nullptr);
      ::setpgid(0, 0);
      // if the supervisor dies (a second Ctrl-C, SIGKILL), the stage is asked to stop as on Ctrl-C
      // instead of running on unwatched (a collector would never end)
      ::prctl(PR_SET_PDEATHSIG, SIGINT);
      if (::getppid() != parent) ::_exit(130);
      const int fd = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (fd < 0) ::_exit(126);  // no log: do not write over the supervisor's terminal
      ::dup2(fd, 1), ::dup2(fd, 2), ::close(fd);
      if (!cwd.empty() && ::chdir(cwd.c_str()) != 0) ::_exit(126);
      ::execv(image.c_str(), argv.data());
      ::_exit(127);
    }
  }
  ~ChildProcess() {
    if (running()) {
      ::kill(-pid_, SIGKILL);  // its process group: the stage and what it started (the analyzer's plotting)
      ::waitpid(pid_, nullptr, 0);
    }
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  bool running() {
    if (done_) return false;
    int st = 0;
    const pid_t w = ::waitpid(pid_, &st, WNOHANG);
    if (w == pid_) {
      done_ = true;
      status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    } else if (w < 0 && errno == ECHILD) {  // reaped elsewhere: it is gone, its status unknown
      done_ = true;
      status_ = 255;
    }
    return !done_;
  }
  // exit status, 128 + signal when killed; -1 while running
  int status() { return running() ? -1 : status_; }
  // Waits up to `seconds` for it to end: its status(), or -1 if still running then.
  int wait(double seconds) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (running() && std::chrono::steady_clock::now() < end)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    return status();
  }
  void signal(int sig) {
    if (running()) ::kill(pid_, sig);
  }
  pid_t pid() const { return pid_; }
  const std::string& log() const { return log_; }

 private:
  std::string log_;
  pid_t pid_ = -1;
  bool done_ = false;
  int status_ = -1;
};

}  // namespace siloflow::study
