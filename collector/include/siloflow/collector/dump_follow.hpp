#pragma once
// Where a LAMMPS / LIGGGHTS dump's frames come from (dump_import.hpp parses them):
//
// - DumpFiles: files written before the import, read to their ends, in the order
//   given; plain text or gzip (`dump custom/gz`, `.gz`), told apart by zlib itself.
// - follow_dump(): a dump still being written, followed while it grows:
//   * one file the code keeps appending to (the LAMMPS default, one multi-frame file),
//   * a named pipe (FIFO) the code writes into (`mkfifo dump.pipe`, then
//     `dump ... dump.pipe` in the input),
//   * per-frame files as they appear, given as a pattern with one '*' (quoted so the
//     shell leaves it: 'post/dump.*.txt', or '.gz' files), taken in the order of the
//     number the '*' stands for.
//   A frame is taken only once it is whole: a line only once its newline is there, a
//   frame only once all its atom lines are (the reader waits for the rest), a per-frame
//   file only once a later one exists or the writer is gone. The input ends when the
//   writer is gone: the pipe's writer closed it, the process `writer_pid` exited (its
//   last bytes are read first), or nothing new came for `idle_timeout` seconds. A pipe
//   that no writer opens within `idle_timeout` is an error, as is a frame cut off at
//   the end (a writer killed mid-frame): "file:line: the file ends inside a frame".
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "siloflow/collector/dump_import.hpp"

namespace siloflow::collector {

// A source of whole frames.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // The next whole frame; false when the input has ended. Throws "file:line: ..." for a
  // malformed or cut-off frame, std::runtime_error for an input that never started.
  virtual bool next(DumpFrame& f) = 0;
  // What is being read, for messages ("3 files", "dump.pipe (pipe)", ...).
  virtual std::string describe() const = 0;
};

class DumpFiles final : public FrameSource {
 public:
  // Throws std::invalid_argument for a directory, a device or a pipe (only --follow reads a
  // pipe). Once `stop` is set, next() throws DumpInterrupted within 4096 lines.
  explicit DumpFiles(std::vector<std::string> paths, const std::atomic<bool>* stop = nullptr);
  bool next(DumpFrame& f) override;
  std::string describe() const override;

 private:
  std::vector<std::string> paths_;
  const std::atomic<bool>* stop_;
  std::size_t file_ = 0;
  std::unique_ptr<DumpReader> reader_;
};

struct FollowOptions {
  double idle_timeout =
      60.0;             // [s] with nothing new before the input ends (a pipe: before a writer must open it); 0 = never
  long writer_pid = 0;  // the input ends once this process has exited and its last bytes are read; 0 = none
  // When set, asked at each look (in the reader's thread): true once the writer is gone (attach: its child exited).
  std::function<bool()> writer_done;
  double poll_interval = 0.05;              // [s] between looks at a file that has not grown
  const std::atomic<bool>* stop = nullptr;  // set (SIGINT/SIGTERM): the input ends at the next look
};

// The source for `--follow` on `what`: a pattern with '*', a named pipe, or a regular
// file. Throws std::invalid_argument for a directory, a missing file (a pattern's
// directory must exist) or a gzip file (follow its per-frame files with a pattern).
std::unique_ptr<FrameSource> follow_dump(const std::string& what, const FollowOptions& o);

}  // namespace siloflow::collector
