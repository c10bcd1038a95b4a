#include "siloflow/collector/bench.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>

#include "siloflow/collector/accumulator.hpp"
#include "siloflow/collector/recording.hpp"
#include "siloflow/proto/messages.hpp"

namespace siloflow::collector {
namespace {
using Clock = std::chrono::steady_clock;
double seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
}  // namespace

// Long (~110 lines) on purpose: one timed sequence (make the snapshots, then decode, bin and
// record them stage by stage), read top to bottom like the table it prints.
CollectorBenchResult run_collector_bench(const CollectorBenchSpec& b) {
  const double d = 1e-3;
  proto::RunInfo info;
  info.run_id = "bench";
  info.dim = b.dim;
  info.d = d;
  info.aperture_radius = (b.dim == 3 ? 3 : 5) * d;
  // the silo grows with N like the sim benchmark's (bench.hpp of sim)
  info.silo_radius = b.dim == 3 ? 10 * d * std::cbrt(static_cast<double>(b.particles) / 20000.0)
                                : 50 * d * std::sqrt(static_cast<double>(b.particles) / 10000.0);
  info.snapshot_interval = 0.01;
  const double H = info.silo_radius, n = static_cast<double>(b.particles);
  // packed column height: N v_grain / (phi A)
  const double height = b.dim == 3 ? n * (std::numbers::pi / 6 * d * d * d) / (0.6 * std::numbers::pi * H * H)
                                   : n * (std::numbers::pi / 4 * d * d) / (0.8 * 2 * H);
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0, 1);
  proto::Snapshot s;
  s.run_id = "bench";
  for (std::int64_t i = 0; i < b.particles; ++i) {
    double x, y = 0;
    if (b.dim == 3) {
      const double r = H * std::sqrt(u(rng)), a = 2 * std::numbers::pi * u(rng);
      x = r * std::cos(a);
      y = r * std::sin(a);
    } else {
      x = H * (2 * u(rng) - 1);
    }
    s.id.push_back(i);
    s.x.push_back(x);
    s.y.push_back(y);
    s.z.push_back(height * u(rng));
    s.vx.push_back(0.01 * (u(rng) - 0.5));
    s.vy.push_back(0);
    s.vz.push_back(-0.1 * u(rng));
  }
  BinningSpec spec;
  spec.kernel = b.kernel;
  spec.transient_time = 0;
  spec.z_max_d = height / d + 1;
  CollectorBenchResult r;
  const double grains = n * b.snapshots;

  // decode
  std::string body;
  s.header.count = static_cast<std::uint64_t>(b.particles);
  proto::MessageView m = proto::snapshot_message("bench", s.header, proto::arrays_of(s), body);
  m.seq = 1;
  const std::vector<std::byte> header = proto::encode_header(m);
  std::vector<proto::Frame> frames{proto::Frame(header)};
  for (const auto& a : m.arrays) frames.emplace_back(static_cast<const std::byte*>(a.data), a.bytes());
  auto t0 = Clock::now();
  std::uint64_t sink = 0;
  for (int k = 0; k < b.snapshots; ++k) {
    const proto::Decoded dec = proto::decode(frames);
    if (!dec.ok) throw std::runtime_error("bench: " + dec.error);
    sink += proto::view_snapshot(dec.message).arrays.id.size();
  }
  r.decode_grains_per_second = grains / seconds(t0);

  // bin
  RunAccumulator acc(spec, info);
  r.bins = static_cast<std::int64_t>(acc.fields().bins());
  t0 = Clock::now();
  for (int k = 0; k < b.snapshots; ++k) {
    s.header.discharge_time = 0.01 * (k + 1);
    acc.add(static_cast<std::uint64_t>(k + 1), s.header, proto::arrays_of(s));
  }
  r.bin_grains_per_second = grains / seconds(t0);

  // bin, with the default region (z up to max(4 R, 10 d)): most of a tall packing is outside
  BinningSpec def = spec;
  def.z_max_d = 0;
  RunAccumulator acc2(def, info);
  r.bins_default = static_cast<std::int64_t>(acc2.fields().bins());
  t0 = Clock::now();
  for (int k = 0; k < b.snapshots; ++k) {
    s.header.discharge_time = 0.01 * (k + 1);
    acc2.add(static_cast<std::uint64_t>(k + 1), s.header, proto::arrays_of(s));
  }
  r.bin_default_grains_per_second = grains / seconds(t0);

  // record
  const std::string path =
      (std::filesystem::path(b.dir) / ("siloflow-bench-" + std::to_string(::getpid()) + ".h5")).string();
  {
    RecordingOptions ro;
    ro.compression = b.compression;
    ro.chunk = 0;  // as the collector
    Recorder rec(path, ro);
    const std::string start = proto::run_info_json(info);
    proto::MessageView ms = proto::body_message(proto::Kind::run_start, "bench", start);
    rec.write(ms);
    rec.flush();
    t0 = Clock::now();
    for (int k = 0; k < b.snapshots; ++k) {
      m.seq = static_cast<std::uint64_t>(k + 1);
      rec.write(m);
      rec.flush();
    }
    r.record_grains_per_second = grains / seconds(t0);
  }
  std::filesystem::remove(path);
  r.total_grains_per_second =
      1.0 / (1.0 / r.decode_grains_per_second + 1.0 / r.bin_grains_per_second + 1.0 / r.record_grains_per_second);
  if (sink == 0) r.total_grains_per_second = 0;  // keeps the decode loop from being optimised away
  return r;
}

}  // namespace siloflow::collector
