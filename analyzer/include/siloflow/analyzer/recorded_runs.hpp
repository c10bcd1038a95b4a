#pragma once
// What `analyze --from` needs from a recording, and no more: the runs it holds and
// each run's fields. The analyzer neither reads recordings nor bins snapshots; it
// talks to the collector only through proto (proto/field_update.hpp) and, for a
// recording, through this one interface. The front end (app/) implements it with
// the collector's reader and accumulator, so that fields rebuilt from a recording
// are the ones the live collector published (same binning code, same defaults).
#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "siloflow/proto/field_update.hpp"

namespace siloflow::analyzer {

class RecordedRuns {
 public:
  virtual ~RecordedRuns() = default;
  virtual const std::string& path() const = 0;
  virtual std::vector<std::string> run_ids() const = 0;  // in file order
  // The run's RunInfo, whether it ended, and its fields as the collector recorded
  // them; nullopt when it recorded no fields for the run.
  virtual std::optional<proto::FieldUpdate> stored_fields(const std::string& run_id) const = 0;
  // The same with the fields rebuilt from every recorded snapshot (with the binning
  // the implementation was given); may stop early, with the snapshots taken so far.
  virtual proto::FieldUpdate rebuilt_fields(const std::string& run_id, const std::atomic<bool>& stop) const = 0;
};

// Opens one recording; throws std::runtime_error for a missing or unreadable file.
using OpenRecording = std::function<std::unique_ptr<RecordedRuns>(const std::string& path)>;

}  // namespace siloflow::analyzer
