#include <spdlog/logger.h>

#include <chrono>
#include <thread>

#include "commands.hpp"
#include "siloflow/collector/recording.hpp"
#include "siloflow/proto/run_stream.hpp"
#include "streaming.hpp"

namespace siloflow::app {
namespace {
struct ReplayOptions {
  std::string file;
  std::vector<std::string> runs;
  proto::StreamOptions stream;
  std::string server_key;
  double rate = 0;
};
}  // namespace

Command add_replay(CLI::App& app) {
  auto o = std::make_shared<ReplayOptions>();
  app.add_option("file", o->file, "the recording (HDF5, written by siloflow collect)")->required();
  app.add_option("--run", o->runs, "replay only these runs (repeatable; default: every run)");
  app.add_option("--rate", o->rate, "snapshots per second (0: as fast as the collector takes them)")
      ->capture_default_str();
  add_stream_options(app, o->stream, o->server_key);
  app.footer("The run ids, run parameters and snapshots are the recorded ones, so a collector fed by a replay\n"
             "computes the same fields as the live one did.\n");
  return [o](Env& env) {
    collector::RecordingReader reader(o->file);
    std::vector<std::string> ids = o->runs.empty() ? reader.run_ids() : o->runs;
    for (const auto& id : ids) (void)reader.run(id);  // unknown runs fail here, naming the known ones
    o->stream.server_public_key = proto::resolve_public_key(o->server_key);
    o->stream.stop = &env.stop;
    proto::StreamSink sink(env.zmq, o->stream, env.log);
    std::uint64_t total = 0;
    for (const auto& id : ids) {
      if (env.stop.load()) break;
      proto::RunInfo info = reader.run_info(id);
      proto::RunStream rs(sink, id);
      rs.start(info);
      if (!sink.active()) break;
      const std::uint64_t n = reader.snapshots(id);
      const auto t0 = std::chrono::steady_clock::now();
      for (std::uint64_t i = 0; i < n && !env.stop.load(); ++i) {
        const proto::Snapshot s = reader.snapshot(id, i);
        rs.snapshot(s.header, proto::arrays_of(s));
        if (o->rate > 0)
          std::this_thread::sleep_until(t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                 std::chrono::duration<double>((i + 1) / o->rate)));
      }
      if (auto e = reader.run_end(id)) rs.end(*e);
      total += n;
      env.log.info("replay: run {}: {} snapshots", id, n);
    }
    sink.flush();
    env.log.info("replay: {} snapshots of {} runs from {}{}", total, ids.size(), o->file,
                 sink.active() ? "" : " (no collector took them)");
    return sink.active() ? 0 : 1;
  };
}

}  // namespace siloflow::app
