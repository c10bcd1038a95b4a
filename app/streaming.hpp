#pragma once
// The options shared by the sources that are not the sim (replay, import-dump):
// where to stream and how long to wait for the collector.
#include <CLI/CLI.hpp>

#include "siloflow/proto/stream_sink.hpp"

namespace siloflow::app {

inline void add_stream_options(CLI::App& app, proto::StreamOptions& o, std::string& server_key) {
  app.add_option("--to", o.endpoint, "the collector's ingest endpoint")->capture_default_str();
  app.add_option("--server-key", server_key, "the collector's CURVE public key (file or Z85), for a remote collector");
  app.add_option("--client-key", o.client_key_file, "this client's CURVE key pair file, for a collector with an allow-list");
  app.add_option("--window", o.window, "unacknowledged snapshots in flight")->capture_default_str();
  app.add_option("--connect-timeout", o.connect_timeout, "seconds to wait for the collector to answer")
      ->capture_default_str();
  app.add_option("--wait-limit", o.wait_limit, "seconds to wait for a collector that went away")->capture_default_str();
}

}  // namespace siloflow::app
