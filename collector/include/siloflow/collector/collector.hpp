#pragma once
// Collector: the running service behind `siloflow collect`.
//
// Sockets (one context, owned by main):
//   ingest   ROUTER, bound at `listen`: run_start / snapshot / heartbeat / run_end
//            from any number of sims (each message names its run), acks back;
//   fields   PUB, bound at `fields`: a field_update of a run every
//            `binning.field_every` of its snapshots and when it ends;
//   requests ROUTER, bound at `requests`: a field_request is answered at once
//            with every run's current field_update then field_request_end (an
//            analyzer that joins late needs no luck); a control message is
//            forwarded to the sim of its run (e.g. "stop": converged).
//
// Per run: a RunAccumulator (nothing of one run reaches another's), the last
// recorded sequence number, and the HDF5 recording. A run's messages are
// recorded strictly in sequence: a duplicate is dropped and acknowledged again;
// one that comes after a lost one is not recorded, and the ack asks the sim to
// send again from the loss (go-back-N), unless the snapshot says the sim no
// longer holds the missing ones (SnapshotHeader::retained_from: a new collector
// or recording, a sim restarted from a checkpoint): then it is recorded and the
// gap is logged and counted. Messages are taken in
// batches; after each batch the recording is flushed and only then are the
// batch's messages acknowledged, so an ack means "on disk".
//
// Started on an existing recording it rebuilds every run's accumulators from
// the recorded snapshots and goes on appending: a sim whose messages were not
// acknowledged sends them again.
#include <atomic>
#include <cstdint>
#include <string>

#include "siloflow/collector/binning_spec.hpp"

namespace spdlog {
class logger;
}
namespace zmq {
class context_t;
}

namespace siloflow::collector {

struct CollectorSpec {
  std::string listen = "private://ingest";
  std::string fields = "private://fields";
  std::string requests = "private://requests";
  std::string recording = "siloflow-recording.h5";  // empty: do not record
  int compression = 1;                              // deflate level of the recorded grain arrays (0: none, fastest)
  std::string curve_key;                            // key file (siloflow keygen) for endpoints beyond this machine
  std::string curve_clients;  // directory of allowed client public keys (*.pub); empty: any client with the server key
  // The file (0600) where the collector writes the key that every control (a `stop`)
  // must carry: only who can read it may stop a run. Empty: RECORDING.control-key; with no
  // recording either, controls are refused.
  std::string control_key_file;
  BinningSpec binning;
  int batch = 64;                    // messages taken between flushes and acks
  std::int64_t exit_after_runs = 0;  // exit once this many runs have ended (0: run until stopped)
  // Runs one collector holds (resumed ones included): a run_start of a new run beyond it is
  // refused (ack status 3), so a client announcing runs by the thousand cannot grow the
  // recording and the collector's memory without bound. A study has at most ~30 runs.
  std::int64_t max_runs = 256;
  double exit_when_idle = 0;   // [s] exit when no message came for this long (0: never)
  double status_seconds = 10;  // wall seconds between status lines (0: none)
};
void validate(const CollectorSpec& s);

struct CollectorStats {
  std::int64_t messages = 0;
  std::int64_t snapshots = 0;
  std::int64_t bad_messages = 0;  // failed decoding or validation; counted and dropped
  std::int64_t duplicates = 0;
  std::int64_t out_of_order = 0;  // messages after a lost one: not recorded, the sim sends again from the loss
  std::int64_t gaps = 0;          // sequence numbers the sim no longer had: missing from the recording
  std::int64_t refused =
      0;  // run_starts refused: a run that belongs to another sim (its token differs), beyond max_runs
  std::int64_t foreign = 0;           // messages for a run from a client that has not announced it: not recorded
  std::int64_t controls_refused = 0;  // controls without this collector's control key: not passed on
  std::int64_t runs = 0;
  std::int64_t runs_ended = 0;  // runs that ended while this collector ran
  std::int64_t field_updates = 0;
  std::int64_t requests = 0;
  std::int64_t grains_binned = 0;
};

// Runs until `stop` is set or an exit condition of the spec is met.
CollectorStats run_collector(zmq::context_t& ctx, const CollectorSpec& spec, spdlog::logger& log,
                             const std::atomic<bool>& stop);

}  // namespace siloflow::collector
