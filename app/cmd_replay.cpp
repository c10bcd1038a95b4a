#include <spdlog/logger.h>

#include <chrono>
#include <cmath>
#include <stdexcept>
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
  SourceOptions source;
};
}  // namespace

Command add_replay(CLI::App& app) {
  auto o = std::make_shared<ReplayOptions>();
  app.add_option("file", o->file, "the recording (HDF5, written by siloflow collect)")->required();
  app.add_option("--run", o->runs, "replay only these runs (repeatable; default: every run)");
  add_source_options(app, o->source);
  app.footer(
      "The run ids, run parameters and snapshots are the recorded ones, so a collector fed by a replay\n"
      "computes the same fields as the live one did.\n");
  return [o](Env& env) {
    if (!(o->source.rate >= 0 && std::isfinite(o->source.rate)))  // -1 replayed at full speed without a word
      throw std::invalid_argument("--rate: must be >= 0 and finite (snapshots per second; 0: as fast as taken)");
    collector::RecordingReader reader(o->file);
    std::vector<std::string> ids = o->runs.empty() ? reader.run_ids() : o->runs;
    for (const auto& id : ids) (void)reader.run(id);  // unknown runs fail here, naming the known ones
    proto::StreamSink sink(env.zmq, o->source.resolved(env.stop), env.log);
    std::uint64_t total = 0;
    for (const auto& id : ids) {
      if (env.stop.load()) break;
      proto::RunInfo info = reader.run_info(id);
      proto::RunStream rs(sink, id);
      rs.start(info);
      if (!sink.active()) break;
      const std::uint64_t n = reader.snapshots(id);
      const Pacer pace(o->source.rate);
      for (std::uint64_t i = 0; i < n && !env.stop.load(); ++i) {
        const proto::Snapshot s = reader.snapshot(id, i);
        rs.snapshot(s.header, proto::arrays_of(s));
        pace.after(i);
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
