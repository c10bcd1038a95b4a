#pragma once
// The HDF5 recording of the collector (docs/hdf5-layout.md is its reference).
//
// Recorder is a proto::Sink: it records the run_start, snapshot and run_end
// messages written to it (other kinds are ignored) into one HDF5 file, one group
// per run (/runs/<run_id>), plus the current Fields of a run (write_fields,
// overwritten in place). RecordingReader reads such a file back, also while it
// is being written and after its writer was killed.
//
// Durability: the caller decides when to flush(). After flush() returns, every
// message written before it survives a SIGKILL of the writing process at any
// later moment: the file is written in HDF5's SWMR mode, whose flushes keep the
// file consistent on disk, and a snapshot only counts as recorded once its
// `seq` entry is stored, which flush() writes after everything else of the
// snapshot is on disk. Objects (a new run, its datasets, run_end, fields) are
// created in a short non-SWMR phase (the file is closed and reopened): they are
// built unlinked, flushed, then linked in one small metadata write.
//
// Resuming: a Recorder constructed on an existing recording (also one left by a
// killed writer) clears HDF5's "file is open for writing" marks itself, drops
// whatever was written after the last flush, and appends: a run_start for a
// recorded run continues that run, snapshots whose seq is not above the run's
// last recorded snapshot are skipped (a sim that re-sends after a collector
// restart does not duplicate them). runs() tells what is already recorded.
//
// Errors are std::runtime_error with one line naming the file and the problem
// ("recording /x/y.h5: cannot create the file (No such file or directory)",
// "recording f.h5: write failed at snapshot seq 17 (disk full? File too
// large)"); HDF5 prints nothing itself. After a failure the Recorder refuses
// further writes; what was flushed before stays readable. Malformed messages
// (a snapshot whose arrays disagree with its header, a snapshot before its run's
// run_start) throw std::invalid_argument and leave the file as it was.
//
// Neither class is thread-safe; one Recorder per file (a second one, in any
// process, is refused while the first is alive).
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "siloflow/proto/fields.hpp"
#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/sink.hpp"

namespace siloflow::collector {

// Root attribute siloflow_recording_version of a recording: 2 since 2026-12-20 (per-grain
// datasets rows x 1, docs/hdf5-layout.md); version 1 files (1-D) are still read, and
// appended to in their own layout.
inline constexpr std::int64_t kRecordingVersion = 2;

struct RecordingOptions {
  int compression = 1;                  // deflate level 0..9 of the per-grain datasets (0: none)
  bool shuffle = true;                  // byte shuffle before deflate
  std::uint64_t chunk = 65536;          // elements per chunk of the per-grain datasets; 0: the first
                                        // snapshot's grain count (clamped to 1024..2^20), so snapshots
                                        // fill whole chunks (what the collector uses)
  std::uint64_t snapshot_chunk = 1024;  // elements per chunk of the per-snapshot datasets
  bool sync = false;                    // flush() also fsync()s (survives a machine crash, not only a kill)
};

// What a recording holds of one run.
struct RecordedRun {
  std::string run_id;
  proto::RunInfo info;                             // from the recorded run_start
  std::uint64_t snapshots = 0;                     // snapshots recorded
  std::uint64_t grains = 0;                        // grain rows over all of them (the sum of their counts)
  std::optional<std::uint64_t> last_snapshot_seq;  // seq of the last snapshot, if any
  std::uint64_t last_seq = 0;                      // highest seq of any recorded message of the run
  bool ended = false;                              // run_end recorded
  bool has_fields = false;                         // fields recorded
};

class Recorder final : public proto::Sink {
 public:
  // Creates `path`, or opens the recording there and appends to it. Throws
  // std::runtime_error ("recording PATH: ...") when it cannot.
  explicit Recorder(std::string path, RecordingOptions options = {});
  ~Recorder() override;  // flushes and closes; never throws (call close() to see errors)

  // Stores the current fields of a run (recorded run_start required),
  // overwriting the previous ones; durable at the next flush().
  void write_fields(const proto::Fields& fields);
  // Makes everything written so far durable (see the header comment).
  void flush() override;
  // Flushes and closes the file; later writes throw. Idempotent. After a failed write (a
  // full disk) nothing more reaches the file: it stays as the failure left it, readable,
  // with every snapshot flushed before the failure.
  void close();

  // The runs in the file, including what was written but not yet flushed.
  std::vector<RecordedRun> runs() const;
  const std::string& path() const;

 private:
  void do_write(const proto::MessageView& m) override;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// What a process that records for its whole life (siloflow collect) does first, before any
// HDF5 call: SIGXFSZ ignored, so that a file size limit (ulimit -f) makes the write fail
// like a full disk instead of killing the process mid-write; and HDF5 not shut down at the
// process's exit, which after a failed write would close the failed file again (the HDF5
// 1.10 library crashed there with SIGSEGV). The recorder closes its files itself.
void prepare_recording_process();

// Read-only access to a recording: works on a file being written (SWMR read)
// and on one left by a killed writer. It sees the file as it was when opened
// (or at the last refresh()).
class RecordingReader {
 public:
  // Throws std::runtime_error for a missing file, a file that is not HDF5 or
  // not a siloflow recording.
  explicit RecordingReader(std::string path);
  ~RecordingReader();
  RecordingReader(RecordingReader&&) noexcept;
  RecordingReader& operator=(RecordingReader&&) noexcept;

  const std::string& path() const;
  std::int64_t version() const;              // the file's siloflow_recording_version
  std::vector<std::string> run_ids() const;  // in file order
  std::vector<RecordedRun> runs() const;
  bool has_run(const std::string& run_id) const;

  // These throw std::runtime_error naming the run and listing the known ones
  // when there is no such run.
  const RecordedRun& run(const std::string& run_id) const;
  proto::RunInfo run_info(const std::string& run_id) const;
  std::string run_start_json(const std::string& run_id) const;  // the run_start body as received
  std::uint64_t snapshots(const std::string& run_id) const;
  // Snapshot i (0-based, in the order recorded) with owned arrays, f32 widened
  // to f64 (as proto::to_snapshot does); std::out_of_range past the end.
  proto::Snapshot snapshot(const std::string& run_id, std::uint64_t i) const;
  std::optional<proto::RunEnd> run_end(const std::string& run_id) const;
  std::optional<proto::Fields> fields(const std::string& run_id) const;

  // Re-opens the file to see what was recorded since.
  void refresh();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace siloflow::collector
