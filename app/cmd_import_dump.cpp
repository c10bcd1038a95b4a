#include <spdlog/logger.h>

#include <chrono>
#include <thread>

#include "commands.hpp"
#include "siloflow/collector/dump_import.hpp"
#include "siloflow/proto/run_stream.hpp"
#include "streaming.hpp"

namespace siloflow::app {
namespace {
struct ImportOptions {
  std::vector<std::string> files;
  collector::DumpImportOptions dump;
  std::vector<double> center{0, 0, 0};
  std::string run_id = "import";
  SourceOptions source;
};
}  // namespace

// Long (~80 lines) on purpose: the options, one per line, as --help lists them.
Command add_import_dump(CLI::App& app) {
  auto o = std::make_shared<ImportOptions>();
  app.add_option("files", o->files, "dump files (dump custom with id x y z vx vy vz), in time order")->required();
  app.add_option("--dim", o->dump.dim, "2 (quasi-2D, y ignored) or 3")->capture_default_str();
  app.add_option("--d", o->dump.d, "grain diameter d [m]")->capture_default_str();
  app.add_option("--R", o->dump.aperture_radius, "aperture radius R [m]")->required();
  app.add_option("--H", o->dump.silo_radius, "silo radius (3D) or half-width (2D) H [m]")->required();
  app.add_option("--density", o->dump.density, "grain density [kg/m^3]")->capture_default_str();
  app.add_option("--gravity", o->dump.gravity, "g [m/s^2]")->capture_default_str();
  app.add_option("--dt", o->dump.dt, "seconds per dump timestep (the code's time step); 0: timestep numbers are times")
      ->capture_default_str();
  app.add_option("--center", o->center, "aperture centre x y z in the dump's coordinates [m]")
      ->expected(3)
      ->capture_default_str();
  app.add_option("--open-step", o->dump.open_step, "timestep at which the aperture opened")->capture_default_str();
  app.add_option("--reinsert-jump", o->dump.reinsert_jump,
                 "an upward jump larger than this [m] is a re-insertion (counts as a crossing); 0 = 10 d")
      ->capture_default_str();
  app.add_option("--run-id", o->run_id, "the run's id in the collector")->capture_default_str();
  add_source_options(app, o->source);
  app.footer("Example: siloflow import-dump dump.*.txt --dim 3 --d 1e-3 --R 5e-3 --H 3e-2 --dt 5e-7 --center 0 0 0\n");
  return [o](Env& env) {
    o->dump.center = {o->center[0], o->center[1], o->center[2]};
    collector::DumpConverter conv(o->dump);
    // read two frames ahead: the run_start needs the snapshot interval
    std::size_t file = 0;
    std::unique_ptr<collector::DumpReader> reader;
    auto next = [&](collector::DumpFrame& f) {
      for (;;) {
        if (!reader) {
          if (file >= o->files.size()) return false;
          reader = std::make_unique<collector::DumpReader>(o->files[file++]);
        }
        if (reader->next(f)) return true;
        reader.reset();
      }
    };
    collector::DumpFrame a, b;
    if (!next(a)) throw std::runtime_error("no frame in " + o->files.front() + ": not a LAMMPS dump?");
    const bool has_b = next(b);
    if (!has_b)
      throw std::runtime_error("one frame only: import-dump needs two or more (crossings are counted between frames)");
    const double interval =
        has_b ? (o->dump.dt > 0 ? o->dump.dt : 1.0) * static_cast<double>(b.timestep - a.timestep) : 0;
    proto::StreamSink sink(env.zmq, o->source.resolved(env.stop), env.log);
    const Pacer pace(o->source.rate);
    proto::RunStream rs(sink, o->run_id);
    rs.start(conv.run_info(o->run_id, static_cast<std::int64_t>(b.id.size()), interval));
    std::int64_t sent = 0;
    proto::SnapshotHeader last{};
    auto emit = [&](collector::DumpFrame& f) {
      const proto::Snapshot s = conv.convert(std::move(f));
      last = s.header;
      rs.snapshot(s.header, proto::arrays_of(s));
      pace.after(static_cast<std::uint64_t>(sent++));
    };
    // the first frame is the reference for the crossings only: the crossings of a first snapshot
    // would cover an interval of unknown start, so it is not streamed
    (void)conv.convert(std::move(a));
    std::string failure;  // a malformed frame after the run started: the run ends as failed
    try {
      emit(b);
      collector::DumpFrame f;
      while (!env.stop.load() && next(f)) emit(f);
    } catch (const std::runtime_error& e) { failure = e.what(); }
    proto::RunEnd end;
    end.reason = !failure.empty() ? "failed" : env.stop.load() ? "interrupted" : "completed";
    end.snapshots = sent;
    end.steps = last.step;
    end.time = last.time;
    end.discharge_time = last.discharge_time;
    end.crossed = conv.crossed();
    end.crossed_mass = conv.crossed_mass();
    rs.end(end);
    sink.flush();
    if (!failure.empty())
      throw std::runtime_error(failure + " (the " + std::to_string(sent) + " frames before it are recorded; run " +
                               o->run_id + " ends as failed)");
    env.log.info(
        "import-dump: {} frames from {} files streamed as run {} (the first is the reference for the "
        "crossings){}",
        sent, o->files.size(), o->run_id, sink.active() ? "" : " (no collector took them)");
    return sink.active() ? 0 : 1;
  };
}

}  // namespace siloflow::app
