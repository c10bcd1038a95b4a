// `siloflow import-dump` (dump files, or one dump followed while written) and
// `siloflow attach` (run an external code as a child, follow its dump, stop it once the
// analyzer finds the run converged): both stream dump frames as a run into a collector.
#include <spdlog/logger.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "commands.hpp"
#include "siloflow/collector/dump_follow.hpp"
#include "siloflow/collector/dump_import.hpp"
#include "siloflow/common/atomic_file.hpp"
#include "siloflow/proto/run_stream.hpp"
#include "siloflow/study/child_process.hpp"
#include "streaming.hpp"

namespace siloflow::app {
namespace {

// The silo and stream options both commands share.
struct DumpRunOptions {
  collector::DumpImportOptions dump;
  std::vector<double> center{0, 0, 0};
  std::string run_id = "import";
  std::string token_file;  // the run's token, kept so that a re-import continues the run
  SourceOptions source;
  collector::FollowOptions follow;
};

void add_dump_run_options(CLI::App& app, DumpRunOptions& o) {
  app.add_option("--dim", o.dump.dim, "2 (quasi-2D, y ignored) or 3")->capture_default_str();
  app.add_option("--d", o.dump.d, "grain diameter d [m]")->capture_default_str();
  app.add_option("--R", o.dump.aperture_radius, "aperture radius R [m]")->required();
  app.add_option("--H", o.dump.silo_radius, "silo radius (3D) or half-width (2D) H [m]")->required();
  app.add_option("--density", o.dump.density, "grain density [kg/m^3] (a dump's mass column takes precedence)")
      ->capture_default_str();
  app.add_option("--gravity", o.dump.gravity, "g [m/s^2]")->capture_default_str();
  app.add_option("--dt", o.dump.dt, "seconds per dump timestep (the code's time step); 0: timestep numbers are times")
      ->capture_default_str();
  app.add_option("--center", o.center, "aperture centre x y z in the dump's coordinates [m]")
      ->expected(3)
      ->capture_default_str();
  app.add_option("--open-step", o.dump.open_step, "timestep at which the aperture opened")->capture_default_str();
  app.add_option("--reinsert-jump", o.dump.reinsert_jump,
                 "an upward jump larger than this [m] is a re-insertion (counts as a crossing); 0 = 10 d")
      ->capture_default_str();
  app.add_option("--run-id", o.run_id, "the run's id in the collector")->capture_default_str();
  app.add_option("--token-file", o.token_file,
                 "keep the run's secret token in FILE (made, 0600, if absent): the same import (or a rerun) with "
                 "the same file may continue the run after a collector restart, and no one else may; without it "
                 "the token is new each time");
  add_source_options(app, o.source);
}

// The options both commands share, checked before any work (a file opened, a child started):
// throws std::invalid_argument naming the option and its allowed range.
void check_dump_run_options(DumpRunOptions& o) {
  o.dump.center = {o.center[0], o.center[1], o.center[2]};
  (void)collector::DumpConverter(o.dump);  // --dim --d --R --H --density --gravity --dt --center --reinsert-jump
  if (!(o.source.rate >= 0 && std::isfinite(o.source.rate)))
    throw std::invalid_argument("--rate: must be >= 0 and finite (snapshots per second; 0: as fast as taken)");
  if (!proto::valid_run_id(o.run_id))
    throw std::invalid_argument("--run-id '" + o.run_id.substr(0, 60) +
                                "': must be 1 to 128 printable characters without spaces");
}

void add_follow_options(CLI::App& app, collector::FollowOptions& f, const char* when) {
  app.add_option("--idle-timeout", f.idle_timeout,
                 std::string(when) +
                     "seconds without new frames after which the writer counts as gone (a pipe: for its writer to "
                     "open it); 0 = never")
      ->capture_default_str();
}

struct Streamed {
  std::int64_t frames = 0;
  bool collector_gone = false;
};

// Streams the frames of `source` as run o.run_id: the first frame is the reference for
// the crossings, the rest are snapshots; the run ends `end_reason()` (asked once the
// frames ran out), or "failed" on a malformed frame (rethrown after the run_end, with
// how many frames are recorded). `on_sink` is given the sink once it exists (attach
// polls it for controls), `on_frame` each streamed frame's header. Throws before anything is
// sent when no collector answers.
Streamed stream_frames(Env& env, DumpRunOptions& o, collector::FrameSource& source,
                       const std::function<std::string()>& end_reason,
                       const std::function<void(proto::StreamSink&)>& on_sink = {},
                       const std::function<void(const proto::SnapshotHeader&)>& on_frame = {}) {
  o.dump.center = {o.center[0], o.center[1], o.center[2]};
  collector::DumpConverter conv(o.dump);
  // read two frames ahead: the run_start needs the snapshot interval
  collector::DumpFrame a, b;
  if (!source.next(a)) throw std::runtime_error("no frame in " + source.describe() + ": not a LAMMPS dump?");
  if (!source.next(b))
    throw std::runtime_error("one frame only in " + source.describe() +
                             ": a run needs two or more (crossings are counted between frames)");
  const double interval = (o.dump.dt > 0 ? o.dump.dt : 1.0) * static_cast<double>(b.timestep - a.timestep);
  proto::RunInfo info = conv.run_info(o.run_id, static_cast<std::int64_t>(b.id.size()), interval);
  if (!o.token_file.empty()) info.token = proto::token_from_file(o.token_file);
  proto::StreamOptions so = o.source.resolved(env.stop);
  so.refused_hint = "give this import its own --run-id, or the --token-file of the import that started that run";
  proto::StreamSink sink(env.zmq, so, env.log);
  const Pacer pace(o.source.rate);
  proto::RunStream rs(sink, o.run_id);
  rs.start(info);
  sink.flush();  // the collector must take the run before any frame is spent on it
  if (!sink.active())
    throw std::runtime_error(!sink.gave_up_because().empty()
                                 ? sink.gave_up_because() + "; nothing was imported"
                                 : "no collector answered at " + o.source.stream.endpoint + " within " +
                                       std::to_string(o.source.stream.connect_timeout) +
                                       " s: start `siloflow collect` (or give its endpoint with --to); nothing was "
                                       "imported");
  if (on_sink) on_sink(sink);
  Streamed out;
  proto::SnapshotHeader last{};
  auto emit = [&](collector::DumpFrame& f) {
    const proto::Snapshot s = conv.convert(std::move(f));
    last = s.header;
    rs.snapshot(s.header, proto::arrays_of(s));
    if (on_frame) on_frame(s.header);
    pace.after(static_cast<std::uint64_t>(out.frames++));
  };
  // the crossings of a first snapshot would cover an interval of unknown start, so it is not streamed
  (void)conv.convert(std::move(a));
  std::string failure;  // a malformed frame after the run started: the run ends as failed
  try {
    emit(b);
    collector::DumpFrame f;
    while (!env.stop.load() && source.next(f)) emit(f);
  } catch (const collector::DumpInterrupted&) {  // Ctrl-C inside a frame: the run ends interrupted
  } catch (const std::runtime_error& e) { failure = e.what(); }
  proto::RunEnd end;
  end.reason = !failure.empty() ? "failed" : end_reason();
  end.snapshots = out.frames;
  end.steps = last.step;
  end.time = last.time;
  end.discharge_time = last.discharge_time;
  end.crossed = conv.crossed();
  end.crossed_mass = conv.crossed_mass();
  rs.end(end);
  sink.flush();
  if (!failure.empty())
    throw std::runtime_error(failure + " (the " + std::to_string(out.frames) + " frames before it are recorded; run " +
                             o.run_id + " ends as failed)");
  out.collector_gone = !sink.active();
  return out;
}

struct ImportOptions : DumpRunOptions {
  std::vector<std::string> files;
  bool follow_growing = false;  // --follow
};

// `cmd` as given, or found on PATH.
std::string find_program(const std::string& cmd) {
  if (cmd.find('/') != std::string::npos) return cmd;
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  std::size_t b = 0;
  while (b <= dirs.size()) {
    const std::size_t e = std::min(dirs.find(':', b), dirs.size());
    const std::filesystem::path p = std::filesystem::path(dirs.substr(b, e - b)) / cmd;
    if (::access(p.c_str(), X_OK) == 0) return p.string();
    b = e + 1;
  }
  throw std::invalid_argument(cmd + ": no such program on PATH (give its full path)");
}

struct AttachOptions : DumpRunOptions {
  std::string dump_path;
  std::vector<std::string> command;
  std::string log;
  std::string workdir;
  std::string stop_file;
  std::string progress_file;
  double discharge_time = 0;
  double stop_grace = 30;
};

// attach --progress-file: what the study's views show (monitor.hpp activity_text), rewritten
// atomically: "starting" until the first frame (the code fills and settles), then the
// discharge time of the last frame, of --discharge-time, with an ETA from the simulated
// time's pace so far.
class ProgressFile {
 public:
  ProgressFile(std::string path, double length) : path_(std::move(path)), length_(length) {
    if (!path_.empty()) write(nlohmann::json{{"phase", "starting"}});
  }
  void frame(const proto::SnapshotHeader& h) {
    using Clock = std::chrono::steady_clock;
    if (path_.empty() || Clock::now() - last_ < std::chrono::seconds(1)) return;
    last_ = Clock::now();
    if (!started_) t0_ = last_, sim0_ = h.discharge_time, started_ = true;
    nlohmann::json j{{"phase", "discharge"}, {"phase_time", h.discharge_time}, {"phase_length", length_}};
    const double wall = std::chrono::duration<double>(last_ - t0_).count(), sim = h.discharge_time - sim0_;
    if (length_ > 0 && wall > 0 && sim > 0) j["eta_s"] = std::max(0.0, (length_ - h.discharge_time) * wall / sim);
    write(j);
  }
  void done() {
    if (!path_.empty()) write(nlohmann::json{{"phase", "done"}});
  }

 private:
  void write(const nlohmann::json& j) {
    try {
      common::write_text_atomically(path_, j.dump());
    } catch (const std::exception&) {}  // only the views miss it
  }
  std::string path_;
  double length_;
  bool started_ = false;
  std::chrono::steady_clock::time_point t0_{}, last_{};
  double sim0_ = 0;
};

}  // namespace

Command add_import_dump(CLI::App& app) {
  auto o = std::make_shared<ImportOptions>();
  app.add_option("files", o->files,
                 "dump files (dump custom with id x y z vx vy vz; plain or .gz), in time order; with --follow one "
                 "file, named pipe or quoted pattern of per-frame files ('dump.*.txt')")
      ->required();
  app.add_flag("--follow", o->follow_growing,
               "follow a dump while the code writes it: a growing file, a named pipe, or per-frame files as they "
               "appear; a frame is taken once whole, the import ends when the writer is gone");
  add_follow_options(app, o->follow, "with --follow: ");
  CLI::Option* writer_pid = app.add_option(
      "--writer-pid", o->follow.writer_pid,
      "with --follow: the writing process; the import ends once it has exited and its last frames are read");
  add_dump_run_options(app, *o);
  app.footer(
      "Examples:\n"
      "  siloflow import-dump dump.*.txt --dim 3 --d 1e-3 --R 5e-3 --H 3e-2 --dt 5e-7 --center 0 0 0\n"
      "  siloflow import-dump --follow dump.silo --writer-pid $(pgrep -n lmp) --dim 3 --R 5e-3 --H 3e-2 --dt 5e-7\n"
      "  siloflow import-dump --follow 'post/dump.*.txt' --dim 3 --R 5e-3 --H 3e-2 --dt 5e-7   # quoted: the files "
      "are yet to come\n"
      "docs/external-engines.md has more (named pipes, LIGGGHTS, LAMMPS).\n");
  return [o, writer_pid](Env& env) {
    check_dump_run_options(*o);
    if (writer_pid->count() > 0 && o->follow.writer_pid <= 0)
      throw std::invalid_argument("--writer-pid " + std::to_string(o->follow.writer_pid) +
                                  ": must be a process id > 0");
    std::unique_ptr<collector::FrameSource> source;
    if (o->follow_growing) {
      if (o->files.size() != 1)
        throw std::invalid_argument("--follow takes one file, pipe or quoted pattern, not " +
                                    std::to_string(o->files.size()) + " (quote a pattern: 'dump.*.txt')");
      if (!(o->follow.idle_timeout >= 0)) throw std::invalid_argument("--idle-timeout: must be >= 0 seconds");
      o->follow.stop = &env.stop;
      source = collector::follow_dump(o->files.front(), o->follow);
    } else {
      source = std::make_unique<collector::DumpFiles>(o->files, &env.stop);
    }
    Streamed s;
    try {
      s = stream_frames(env, *o, *source, [&] { return env.stop.load() ? "interrupted" : "completed"; });
    } catch (const collector::DumpInterrupted& e) {  // before the run started: nothing was sent
      env.log.info("import-dump: {} before the run started; nothing was imported", e.what());
      return 130;
    }
    env.log.info("import-dump: {} frames from {} streamed as run {} (the first is the reference for the crossings){}",
                 s.frames, source->describe(), o->run_id,
                 s.collector_gone ? " (the collector went away: not all were recorded)" : "");
    return s.collector_gone ? 1 : 0;
  };
}

// Long (~90 lines) on purpose: the child's life (start, wait for its dump, stop on a
// control, grace, kill) in the order it happens.
Command add_attach(CLI::App& app) {
  auto o = std::make_shared<AttachOptions>();
  app.add_option("--dump", o->dump_path,
                 "the dump the code writes: a file it appends to, a named pipe, or a quoted pattern of per-frame "
                 "files ('post/dump.*.txt')")
      ->required();
  app.add_option("command", o->command, "the code to run, after --: e.g. -- mpirun -np 2 liggghts -in in.silo")
      ->required();
  app.add_option("--log", o->log, "where the code's output goes (default: RUN_ID.log)");
  app.add_option("--workdir", o->workdir, "the directory the code runs in (default: this one)");
  app.add_option("--progress-file", o->progress_file,
                 "write the run's progress here as JSON (phase, discharge time, ETA), for siloflow study's views");
  app.add_option("--discharge-time", o->discharge_time,
                 "the discharge the code will run [s], for the progress's ETA (0: unknown)")
      ->capture_default_str();
  app.add_option("--stop-file", o->stop_file,
                 "on a stop, first create this file (an input that checks it, e.g. LAMMPS fix halt with "
                 "is_file(), ends its run and writes its restart), and signal the code only if it has not ended "
                 "after --stop-grace seconds");
  app.add_option("--stop-grace", o->stop_grace,
                 "seconds the code has to end after a stop (SIGINT to its process group) before SIGTERM, then SIGKILL")
      ->capture_default_str();
  o->follow.idle_timeout = 0;  // the code's exit ends the run
  o->run_id = "attach";
  add_follow_options(app, o->follow, "");
  add_dump_run_options(app, *o);
  app.footer(
      "Runs the code as a child in its own process group, follows its dump into the collector while it runs, and\n"
      "stops it cleanly (SIGINT to the group, its last frames still recorded) when the analyzer asks the run to\n"
      "stop (analyze --stop-converged). Example:\n"
      "  siloflow attach --dump dump.silo --dim 3 --R 5e-3 --H 3e-2 --dt 5e-7 --run-id R5 -- mpirun -np 2 liggghts "
      "-in in.silo\n");
  return [o](Env& env) {
    check_dump_run_options(*o);
    if (o->log.empty()) o->log = o->run_id + ".log";
    if (!o->workdir.empty() && !std::filesystem::is_directory(o->workdir))
      throw std::invalid_argument("--workdir " + o->workdir + ": no such directory");
    std::vector<std::string> args(o->command.begin() + 1, o->command.end());
    study::ChildProcess child(args, o->log, std::filesystem::absolute(find_program(o->command.front())).string(),
                              o->workdir);
    env.log.info("attach: started {} (pid {}, its output in {})", o->command.front(), child.pid(), o->log);
    ProgressFile progress(o->progress_file, o->discharge_time);
    bool stop_sent = false, interrupted = false;
    // A stop: the stop file if there is one (then a signal only for a code that did not end within the grace),
    // else SIGINT to the group; SIGTERM after the grace, SIGKILL 5 s later.
    auto stop_child = [&](const std::string& why) {
      if (stop_sent || !child.running()) return;
      interrupted = why == "interrupted";
      const bool by_file = !o->stop_file.empty() && !interrupted;
      if (by_file) {
        env.log.info("attach: {}: creating the stop file {}", why, o->stop_file);
        std::ofstream(o->stop_file) << "stop\n";
      } else {
        env.log.info("attach: {}: SIGINT to {}'s process group", why, o->command.front());
        ::kill(-child.pid(), SIGINT);
      }
      stop_sent = true;
      // the signals still to come, the first after the grace, each next 5 s later while the group lives
      std::vector<int> escalation{SIGTERM, SIGKILL};
      if (by_file) escalation.insert(escalation.begin(), SIGINT);
      std::thread([pid = child.pid(), grace = o->stop_grace, escalation] {
        std::this_thread::sleep_for(std::chrono::duration<double>(grace));
        for (const int sig : escalation) {
          if (::kill(-pid, sig) != 0) return;  // the group is gone
          std::this_thread::sleep_for(std::chrono::seconds(5));
        }
      }).detach();
    };
    proto::StreamSink* sink = nullptr;
    o->follow.writer_done = [&] {
      if (sink)
        for (const auto& c : sink->take_controls())
          if (c.find("\"stop\"") != std::string::npos) stop_child("the collector passed on a stop");
      if (env.stop.load()) stop_child("interrupted");
      return !child.running();
    };
    // the code may take a while to create its dump
    const bool pattern = o->dump_path.find('*') != std::string::npos;
    while (!pattern && !std::filesystem::exists(o->dump_path)) {
      if (!child.running())
        throw std::runtime_error(o->command.front() + " exited (status " + std::to_string(child.status()) +
                                 ") before writing " + o->dump_path + "; its output is in " + o->log);
      if (env.stop.load()) return 130;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    const auto source = collector::follow_dump(o->dump_path, o->follow);
    const Streamed s = stream_frames(
        env, *o, *source,
        [&] {
          child.wait(o->stop_grace + 10);
          if (interrupted) return std::string("interrupted");  // a study resumes it
          if (stop_sent) return std::string("stopped");
          return std::string(child.status() == 0 ? "completed" : "failed");
        },
        [&](proto::StreamSink& k) { sink = &k; }, [&](const proto::SnapshotHeader& h) { progress.frame(h); });
    sink = nullptr;
    progress.done();
    env.log.info("attach: {} frames streamed as run {}; {} {} {}", s.frames, o->run_id, o->command.front(),
                 stop_sent ? "stopped" : "ended",
                 child.status() < 0 ? "" : "(status " + std::to_string(child.status()) + ")");
    if (s.collector_gone) return 1;
    if (interrupted) return 130;
    if (stop_sent) return 0;
    return child.status() == 0 ? 0 : 1;
  };
}

}  // namespace siloflow::app
