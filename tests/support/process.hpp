#pragma once
// Real processes for the integration tests: start `siloflow SUBCOMMAND ...` with
// its output in a log file, wait for it with a deadline, signal it.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "siloflow/study/child_process.hpp"

namespace siloflow::test {

class Process : public study::ChildProcess {
 public:
  Process(std::vector<std::string> args, std::string log_path)
      : ChildProcess(std::move(args), truncated(std::move(log_path)), SILOFLOW_BINARY) {}
  std::string output() const {
    std::ifstream in(log());
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

 private:
  static std::string truncated(std::string path) {
    std::ofstream(path, std::ios::trunc);
    return path;
  }
};

// Polls `pred` every 20 ms until it holds or `seconds` pass.
template <class Pred> bool eventually(double seconds, Pred pred) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return pred();
}

}  // namespace siloflow::test
