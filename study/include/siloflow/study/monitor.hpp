#pragma once
// Live views of a study directory, read from the files the stages write there
// (nothing else is shared with the running processes):
//   report.json, fields.json  the analyzer's (docs/report.md), rewritten atomically
//   status.json               the study supervisor's: per run its state (queued, running,
//                             finished, failed, interrupted, done-before),
//                             the collector's restarts, the elapsed time
//   *.png                     the analyzer's figures, drawn when a study ends
// Two views: a text block redrawn in place on a terminal (`TerminalView`), and a
// small HTTP server (`HttpMonitor`) serving those files and a page
// (app/monitor/page.html, embedded) whose plots refresh as the report changes.
// `siloflow study` runs both; `siloflow monitor DIR` runs them on any directory.
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace siloflow::study {

// The parsed JSON file, or nullopt when it is missing or not (yet) valid JSON.
std::optional<nlohmann::json> read_json_file(const std::filesystem::path& p);

// "v +- e" of j[key] and j[key_err]; "n/a" when the value is null or missing.
std::string plus_minus(const nlohmann::json& j, const char* key, const char* fmt = "{:.4g}");

// What a sim is doing, from its io.progress_file: "settle 40 %, ETA 3 min 10 s",
// "discharge 0.312 of 1 s, ETA 12 min 05 s"; "" when the file is missing or not valid.
std::string activity_text(const std::filesystem::path& progress_file);

// The text of the terminal view of `dir`: one line per run (state, simulated
// time, snapshots, v_z(0,0) and W with errors, converged) and the study's
// g lambda and k2 with errors.
std::string study_view(const std::filesystem::path& dir);

// Prints a block of text; on a terminal each block replaces the previous one
// in place (cursor up, clear to the end), elsewhere (a log, a pipe) blocks follow
// one another.
class TerminalView {
 public:
  explicit TerminalView(bool in_place);
  void show(const std::string& text);
  // the next block starts below the last one (after other output was printed)
  void detach() { lines_ = 0; }

 private:
  bool in_place_;
  int lines_ = 0;
};

// Serves `dir` over HTTP on `address` ("HOST:PORT"; PORT 0 picks a free port):
//   /             the monitor page
//   /report.json  /fields.json  /status.json   the files (404 until they exist)
//   /plots/NAME.png                            the figures
// Only regular files in `dir` itself are served (a symbolic link is a 404). A request's
// head must arrive within 2 s of its connection (at most 16 KB), and until it has it
// holds no worker, so clients that send slowly or not at all cannot hold the page
// (study/src/guarded_server.hpp); kHttpWorkers requests are answered at once, one per
// connection. A second monitor cannot bind the same port.
// Listens on its own thread from construction until destruction. Throws
// std::runtime_error naming the address when it cannot listen.
inline constexpr int kHttpWorkers = 256;

class HttpMonitor {
 public:
  HttpMonitor(std::filesystem::path dir, const std::string& address);
  ~HttpMonitor();
  HttpMonitor(const HttpMonitor&) = delete;
  HttpMonitor& operator=(const HttpMonitor&) = delete;
  const std::string& url() const { return url_; }
  // false when it listens beyond this machine (any address but loopback): every host
  // that can reach it reads the study, so callers warn
  bool local() const { return local_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string url_;
  bool local_ = true;
};

// The page served at /.
const std::string& monitor_page();

}  // namespace siloflow::study
