#pragma once
// The two ways a source (sim, replay, import-dump) sends its messages.
//
// StreamSink: the lossless path to a collector. A DEALER socket connected to
// the collector's ROUTER. Every run_start, snapshot and run_end is kept until
// the collector acknowledges it (an ack says "recorded and flushed up to seq");
// at most `window` unacknowledged messages are in flight, so a slow collector
// slows the source and nothing is dropped. When no ack comes for `ack_timeout`
// seconds the unacknowledged messages are sent again (the collector may have
// restarted; it drops duplicates by sequence number); an ack saying "unknown
// run" makes the sink send that run's run_start first, and one saying "resend"
// (a message after a lost one arrived first) sends again everything after the
// last message the collector holds: the collector records each run's messages
// strictly in sequence. If no collector
// answers the first run_start within `connect_timeout`, the sink says so once
// and drops everything (the run goes on as without streaming); if the collector
// goes away mid-run and stays away past `wait_limit`, likewise.
//
// Every snapshot carries, in its header's `retained_from`, the lowest sequence
// number the sink can still send again, so a collector that finds an older gap
// (a new collector, a sim restarted from a checkpoint) records on and counts the
// gap instead of asking for what no longer exists. While no collector is
// connected nothing piles up in the socket (ZMQ_IMMEDIATE): the kept messages
// are sent when one is. When the stop flag is set, waiting ends after
// ack_timeout (what is unacknowledged is reported).
//
// PublishSink: the lossy path for monitors. A PUB socket; a monitor that falls
// behind (queue past `high_water_mark`) or is not there loses messages without
// the sim waiting; sequence numbers let a monitor see its gaps (ZeroMQ drops
// them silently, so the sender cannot count them).
#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "siloflow/proto/sink.hpp"
#include "siloflow/proto/zmq_io.hpp"

namespace spdlog {
class logger;
}

namespace siloflow::proto {

struct StreamOptions {
  std::string endpoint = "private://ingest";
  std::string server_public_key;  // CURVE (Z85), for a collector beyond this machine
  std::string client_key_file;    // this client's key pair (siloflow keygen), for a collector with an allow-list
  int window = 8;                 // unacknowledged messages before write() waits
  double connect_timeout = 2.0;   // [s] for the first acknowledgement
  double ack_timeout = 3.0;       // [s] without an ack before resending
  double wait_limit = 600.0;      // [s] without progress from a vanished collector before giving up
  const std::atomic<bool>* stop = nullptr;  // set (SIGINT/SIGTERM): stop waiting after ack_timeout
  // What the refused source should do, in the error when the collector refuses its run
  // (another sim or import owns the run id): a sim's options by default.
  std::string refused_hint =
      "give this sim its own stream.run_id, or continue that run from its checkpoint with io.restart_file";
};

class StreamSink final : public Sink {
 public:
  StreamSink(zmq::context_t& ctx, StreamOptions opt, spdlog::logger& log);
  ~StreamSink() override;

  void flush() override;  // waits until every message is acknowledged (or given up)
  bool active() const { return active_; }
  // Why streaming stopped ("" while active, or when no collector ever answered is all it knows).
  const std::string& gave_up_because() const { return why_; }
  std::uint64_t resent() const { return resent_; }
  std::uint64_t waits() const { return waits_; }  // times write() had to wait for the window
  // Control messages (e.g. "stop") that came back from the collector, oldest first.
  std::vector<std::string> take_controls();

 private:
  struct Pending {
    Kind kind;
    std::string run_id;
    std::uint64_t seq;
    std::string body;
    std::vector<ArrayView> meta;                 // names, types, counts (data re-pointed at send)
    std::vector<std::vector<std::byte>> arrays;  // owned copies
    bool sent = false;
    std::chrono::steady_clock::time_point sent_at{};
  };
  void do_write(const MessageView& m) override;
  void send_pending(Pending& p);
  void service();                             // (re)sends what is due
  void pump(std::chrono::milliseconds wait);  // reads acks and controls
  bool wait_for(std::size_t max_pending, double limit_s, bool first);
  void give_up(const std::string& why);
  bool repeated(std::map<std::string, std::pair<std::uint64_t, std::chrono::steady_clock::time_point>>& marks,
                const std::string& run, std::uint64_t seq);

  zmq::socket_t sock_;
  StreamOptions opt_;
  spdlog::logger& log_;
  std::deque<Pending> pending_;
  std::map<std::string, Pending> run_starts_;
  std::map<std::string, std::pair<std::uint64_t, std::chrono::steady_clock::time_point>> resend_marks_, unknown_marks_;
  std::vector<std::string> controls_;
  bool active_ = true;
  std::string why_;
  bool acknowledged_once_ = false;
  std::uint64_t resent_ = 0, waits_ = 0;
  std::chrono::steady_clock::time_point last_ack_, last_progress_;
};

struct PublishOptions {
  std::string endpoint;     // bound here (this machine only, unless CURVE keys)
  int high_water_mark = 4;  // messages queued per monitor before dropping
};

class PublishSink final : public Sink {
 public:
  PublishSink(zmq::context_t& ctx, PublishOptions opt, const CurveKeys* keys = nullptr);

 private:
  void do_write(const MessageView& m) override;
  zmq::socket_t sock_;
};

}  // namespace siloflow::proto
