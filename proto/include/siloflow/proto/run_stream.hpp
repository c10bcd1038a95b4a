#pragma once
// RunStream: the emitting side of one run. It stamps every message of the run
// with the next sequence number (run_start is 0, then one per snapshot, run_end
// last; heartbeats carry the last number without taking a new one) and writes it
// to a sink. A restarted run continues its numbering (next_seq from the
// checkpoint) and announces itself again with run_start (always number 0), so a
// collector sees one contiguous sequence.
#include <cstdint>
#include <string>

#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/sink.hpp"

namespace siloflow::proto {

class RunStream {
 public:
  RunStream(Sink& sink, std::string run_id, std::uint64_t next_seq = 0)
      : sink_(sink), run_id_(std::move(run_id)), next_(next_seq) {}

  // run_start with info.token, or (empty) a fresh token made once per stream
  void start(const RunInfo& info);
  void snapshot(const SnapshotHeader& h, const SnapshotArrays& a);
  void heartbeat(const Heartbeat& h);
  void end(const RunEnd& e);

  const std::string& run_id() const { return run_id_; }
  std::uint64_t next_seq() const { return next_; }
  const std::string& token() const { return token_; }
  Sink& sink() { return sink_; }

 private:
  Sink& sink_;
  std::string run_id_;
  std::uint64_t next_;
  std::string token_;
};

}  // namespace siloflow::proto
