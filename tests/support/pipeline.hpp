#pragma once
// Shared by the integration tests: a temporary place with ipc endpoints, the
// collector's field request as a handshake, and a small quasi-2D sim.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "siloflow/collector/recording.hpp"
#include "siloflow/proto/field_update.hpp"
#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/zmq_io.hpp"

namespace siloflow::test {

namespace fs = std::filesystem;

// A fresh directory and ipc endpoints per test (tests run side by side).
struct Place {
  fs::path dir;
  std::string listen, fields, requests;
  explicit Place(const std::string& name) {
    dir = fs::path(::testing::TempDir()) / ("siloflow_it_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    listen = "ipc://" + (dir / "in").string();
    fields = "ipc://" + (dir / "fields").string();
    requests = "ipc://" + (dir / "req").string();
  }
  Place(const Place&) = delete;
  ~Place() {
    // kept when a test failed, or with SILOFLOW_KEEP_TEST_DIRS set (to look at the outputs)
    if (!::testing::Test::HasFailure() && !std::getenv("SILOFLOW_KEEP_TEST_DIRS")) fs::remove_all(dir);
  }
  std::string path(const std::string& f) const { return (dir / f).string(); }
  std::vector<std::string> collect_args(const std::string& recording) const {
    return {"collect",
            "--listen",
            listen,
            "--fields",
            fields,
            "--requests",
            requests,
            "--record",
            recording,
            "--set",
            "collect.status_seconds=0",
            "--set",
            "binning.transient_time=0"};
  }
};

// Asks the collector for every run's fields; nullopt if it does not answer in time.
inline std::optional<std::vector<proto::FieldUpdate>> request_fields(zmq::context_t& ctx, const std::string& ep,
                                                                     double seconds) {
  zmq::socket_t s(ctx, zmq::socket_type::dealer);
  s.set(zmq::sockopt::linger, 0);
  s.connect(ep);
  proto::send(s, proto::body_message(proto::Kind::field_request, "", ""));
  std::vector<proto::FieldUpdate> out;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    zmq::pollitem_t it{s.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&it, 1, std::chrono::milliseconds(50)) <= 0) continue;
    proto::Received r;
    while (proto::receive(s, r, false, true)) {
      if (!r.ok()) return std::nullopt;
      if (r.message().kind == proto::Kind::field_request_end) return out;
      out.push_back(proto::parse_field_update(r.message()));
    }
  }
  return std::nullopt;
}

inline bool collector_ready(zmq::context_t& ctx, const Place& p) {
  return request_fields(ctx, p.requests, 0.5).has_value();
}

// A small quasi-2D sim streaming `every` steps to the place's collector.
inline std::vector<std::string> sim_args(const std::string& endpoint, const std::string& run_id, int grains, double R_d,
                                         int every, double discharge = 0.05) {
  return {"sim",
          "--preset",
          "quick-2d",
          "--set",
          "particles.count=" + std::to_string(grains),
          "--set",
          "geometry.silo_radius_d=12",
          "--set",
          "geometry.aperture_radius_d=" + std::to_string(R_d),
          "--set",
          "run.settle_time=0.02",
          "--set",
          "run.discharge_time=" + std::to_string(discharge),
          "--set",
          "run.threads=1",
          "--set",
          "io.progress_seconds=0",
          "--set",
          "stream.endpoint=" + endpoint,
          "--set",
          "stream.run_id=" + run_id,
          "--set",
          "stream.snapshot_every=" + std::to_string(every),
          "--set",
          "stream.connect_timeout=30",
          "--set",
          "stream.wait_limit=60"};
}

// Sequence numbers of the recorded snapshots are 1..n without a gap or a repeat.
inline void expect_contiguous(const collector::RecordingReader& rec, const std::string& id) {
  const std::uint64_t n = rec.snapshots(id);
  for (std::uint64_t i = 0; i < n; ++i) ASSERT_EQ(rec.snapshot(id, i).seq, i + 1) << "run " << id << " snapshot " << i;
}

// The processes whose command line has an argument containing `needle` (e.g. a
// test directory's path: the stages a study started there).
inline std::vector<pid_t> pids_with_argument(const std::string& needle) {
  std::vector<pid_t> out;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream in(e.path() / "cmdline");
    std::string arg;
    while (std::getline(in, arg, '\0'))
      if (arg.find(needle) != std::string::npos) {
        out.push_back(static_cast<pid_t>(std::stol(name)));
        break;
      }
  }
  return out;
}

}  // namespace siloflow::test
