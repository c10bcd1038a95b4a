#pragma once
// The options shared by the sources that are not the sim (replay, import-dump):
// where to stream, how long to wait for the collector, and how fast to send.
#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <thread>

#include "siloflow/proto/stream_sink.hpp"
#include "siloflow/proto/zmq_io.hpp"

namespace siloflow::app {

struct SourceOptions {
  proto::StreamOptions stream;
  std::string server_key;
  double rate = 0;  // snapshots per second (0: as fast as the collector takes them)

  // The stream options with the server key resolved and the stop flag attached.
  proto::StreamOptions resolved(const std::atomic<bool>& stop) const {
    proto::StreamOptions o = stream;
    o.server_public_key = proto::resolve_public_key(server_key);
    o.stop = &stop;
    return o;
  }
};

inline void add_source_options(CLI::App& app, SourceOptions& s) {
  auto& o = s.stream;
  app.add_option("--rate", s.rate, "snapshots per second (0: as fast as the collector takes them)")
      ->capture_default_str();
  app.add_option("--to", o.endpoint, "the collector's ingest endpoint")->capture_default_str();
  app.add_option("--server-key", s.server_key,
                 "the collector's CURVE public key (file or Z85), for a remote collector");
  app.add_option("--client-key", o.client_key_file,
                 "this client's CURVE key pair file, for a collector with an allow-list");
  app.add_option("--window", o.window, "unacknowledged snapshots in flight")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  app.add_option("--connect-timeout", o.connect_timeout, "seconds to wait for the collector to answer")
      ->capture_default_str();
  app.add_option("--wait-limit", o.wait_limit, "seconds to wait for a collector that went away")->capture_default_str();
}

// Keeps a source at `rate` snapshots per second from its start (no pacing at 0).
class Pacer {
 public:
  explicit Pacer(double rate) : rate_(rate), t0_(std::chrono::steady_clock::now()) {}
  // Call after sending snapshot number i (0-based): sleeps until (i + 1) / rate after the start.
  void after(std::uint64_t i) const {
    if (rate_ <= 0) return;
    std::this_thread::sleep_until(t0_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                            std::chrono::duration<double>(static_cast<double>(i + 1) / rate_)));
  }

 private:
  double rate_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace siloflow::app
