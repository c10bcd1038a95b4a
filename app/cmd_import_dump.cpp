#include <spdlog/logger.h>

#include <chrono>
#include <thread>

#include "commands.hpp"
#include "siloflow/collector/dump_follow.hpp"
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
  bool follow = false;
  collector::FollowOptions follow_opt;
};
}  // namespace

// Long (~80 lines) on purpose: the options, one per line, as --help lists them.
Command add_import_dump(CLI::App& app) {
  auto o = std::make_shared<ImportOptions>();
  app.add_option("files", o->files,
                 "dump files (dump custom with id x y z vx vy vz; plain or .gz), in time order; with --follow one "
                 "file, named pipe or quoted pattern of per-frame files ('dump.*.txt')")
      ->required();
  app.add_flag("--follow", o->follow,
               "follow a dump while the code writes it: a growing file, a named pipe, or per-frame files as they "
               "appear; a frame is taken once whole, the import ends when the writer is gone");
  app.add_option("--idle-timeout", o->follow_opt.idle_timeout,
                 "with --follow: seconds without new frames after which the writer counts as gone (a pipe: for its "
                 "writer to open it); 0 = never")
      ->capture_default_str();
  app.add_option("--writer-pid", o->follow_opt.writer_pid,
                 "with --follow: the writing process; the import ends once it has exited and its last frames are read");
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
  app.footer(
      "Examples:\n"
      "  siloflow import-dump dump.*.txt --dim 3 --d 1e-3 --R 5e-3 --H 3e-2 --dt 5e-7 --center 0 0 0\n"
      "  siloflow import-dump --follow dump.silo --writer-pid $(pgrep -n lmp) --dim 3 --R 5e-3 --H 3e-2 --dt 5e-7\n"
      "  siloflow import-dump --follow 'post/dump.*.txt' --dim 3 --R 5e-3 --H 3e-2 --dt 5e-7   # quoted: the files "
      "are yet to come\n");
  return [o](Env& env) {
    o->dump.center = {o->center[0], o->center[1], o->center[2]};
    collector::DumpConverter conv(o->dump);
    std::unique_ptr<collector::FrameSource> source;
    if (o->follow) {
      if (o->files.size() != 1)
        throw std::invalid_argument("--follow takes one file, pipe or quoted pattern, not " +
                                    std::to_string(o->files.size()) + " (quote a pattern: 'dump.*.txt')");
      if (!(o->follow_opt.idle_timeout >= 0)) throw std::invalid_argument("--idle-timeout: must be >= 0 seconds");
      o->follow_opt.stop = &env.stop;
      source = collector::follow_dump(o->files.front(), o->follow_opt);
    } else {
      source = std::make_unique<collector::DumpFiles>(o->files);
    }
    // read two frames ahead: the run_start needs the snapshot interval
    collector::DumpFrame a, b;
    if (!source->next(a)) throw std::runtime_error("no frame in " + source->describe() + ": not a LAMMPS dump?");
    const bool has_b = source->next(b);
    if (!has_b)
      throw std::runtime_error("one frame only in " + source->describe() +
                               ": import-dump needs two or more (crossings are counted between frames)");
    const double interval =
        has_b ? (o->dump.dt > 0 ? o->dump.dt : 1.0) * static_cast<double>(b.timestep - a.timestep) : 0;
    proto::StreamSink sink(env.zmq, o->source.resolved(env.stop), env.log);
    const Pacer pace(o->source.rate);
    proto::RunStream rs(sink, o->run_id);
    rs.start(conv.run_info(o->run_id, static_cast<std::int64_t>(b.id.size()), interval));
    sink.flush();  // the collector must take the run before any frame is spent on it
    if (!sink.active())
      throw std::runtime_error("no collector answered at " + o->source.stream.endpoint + " within " +
                               std::to_string(o->source.stream.connect_timeout) +
                               " s: start `siloflow collect` (or give its endpoint with --to); nothing was imported");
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
      while (!env.stop.load() && source->next(f)) emit(f);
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
        "import-dump: {} frames from {} streamed as run {} (the first is the reference for the "
        "crossings){}",
        sent, source->describe(), o->run_id, sink.active() ? "" : " (the collector went away: not all were recorded)");
    return sink.active() ? 0 : 1;
  };
}

}  // namespace siloflow::app
