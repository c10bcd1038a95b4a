// `siloflow study`: a whole study (several aperture radii) through the real
// pipeline. The supervisor starts one collector, one analyzer and one sim per
// radius as separate processes of this binary, runs as many sims at once as the
// machine has cores, restarts a collector or analyzer that dies, reports a sim
// that fails and goes on, and leaves in OUT:
//   study.toml      the resolved study (a resumed study reads it back)
//   recording.h5    every snapshot (the collector's)
//   report.json, fields.json, *.png, *.svg   the analyzer's
//   status.json     the supervisor's state (monitor.hpp), rewritten each second
//   checkpoints/    one sim checkpoint per run, written every few snapshots
//   packing.h5      with study.shared_fill: the packing every run starts from
//   logs/           each process's output
// Run again on the same OUT, it resumes: runs that completed (or were stopped
// once converged) are kept, the others continue from their checkpoints (a run
// without one starts again; the sim is deterministic, so the collector drops
// what it already has). The stages talk over ipc sockets in /tmp.
#include <spdlog/logger.h>
#include <unistd.h>

#include <sched.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>
#include <zmq.hpp>

#include "child_process.hpp"
#include "commands.hpp"
#include "monitor.hpp"
#include "study_spec.hpp"
#include "text_file.hpp"
#include "siloflow/analyzer/report.hpp"
#include "siloflow/common/atomic_file.hpp"
#include "siloflow/collector/recording.hpp"
#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/zmq_io.hpp"

namespace siloflow::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Waits until the collector answers a field request; false when it does not in
// `seconds`, exits first, or `stop` is set.
bool collector_answers(zmq::context_t& ctx, const std::string& ep, double seconds, ChildProcess& col,
                       const std::atomic<bool>& stop) {
  zmq::socket_t s(ctx, zmq::socket_type::dealer);
  s.set(zmq::sockopt::linger, 0);
  s.connect(ep);
  proto::send(s, proto::body_message(proto::Kind::field_request, "", ""), true);
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < end && col.running() && !stop) {
    zmq::pollitem_t it{s.handle(), 0, ZMQ_POLLIN, 0};
    if (proto::poll(&it, 1, std::chrono::milliseconds(100)) <= 0) continue;
    proto::Received r;
    while (proto::receive(s, r, false, true))
      if (r.ok() && r.message().kind == proto::Kind::field_request_end) return true;
  }
  return false;
}

// The last non-empty line of a log file (for an error message).
std::string last_line(const std::string& path) {
  std::ifstream in(path);
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  return last;
}

// The cores this process may run on (its affinity mask: a Slurm cpuset, taskset).
unsigned usable_cores() {
  cpu_set_t set;
  if (::sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1u, std::thread::hardware_concurrency());
}

// Removes the study's ipc socket files on every way out.
struct IpcFiles {
  std::string base;  // /tmp/siloflow-study-PID-
  ~IpcFiles() {
    std::error_code ec;
    for (const char* s : {"in", "fields", "req"}) fs::remove(base + s, ec);
  }
};



// A collector or analyzer: restarted (same arguments) when it dies unasked.
struct Stage {
  Stage(std::string n, std::vector<std::string> a, std::string l) : name(std::move(n)), args(std::move(a)), log(std::move(l)) {}
  std::string name;
  std::vector<std::string> args;
  std::string log;
  std::unique_ptr<ChildProcess> p;
  int restarts = 0;
  std::vector<Clock::time_point> recent;  // restarts in the last 10 minutes
  bool pending = false;                   // died; to be started again at next_start
  Clock::time_point next_start{};         // back-off: 1, 2, 4, 8 s between restarts
  void start() { p = std::make_unique<ChildProcess>(args, log); }
  bool running() const { return p && p->running(); }
  bool finished() const { return p && !p->running() && p->status() == 0; }
};

struct RunSlot {
  explicit RunSlot(StudyRun r) : run(std::move(r)) {}
  StudyRun run;
  std::string state = "queued";  // queued running finished failed interrupted done-before
  bool restart = false;          // from its checkpoint
  std::unique_ptr<ChildProcess> p;
  int exit_status = -1;
};

struct Options {
  std::string preset = "quick-2d", config, out = "siloflow-study", http = "127.0.0.1:8470";
  std::vector<std::string> sets;
  bool list_keys = false, list_presets = false, print_config = false;
  CLI::Option* preset_opt = nullptr;
};

// The study the options name: --config, or --preset, or (with neither) `stored`
// when resuming, or the default preset; then the --set overrides.
StudySpec resolve(const Options& o, const std::optional<StudySpec>& stored) {
  StudySpec s;
  if (!o.config.empty()) apply_study_toml(s, read_text_file(o.config), o.config);
  else if (o.preset_opt->count() == 0 && stored) s = *stored;
  else apply_study_toml(s, study_preset_text(o.preset), "preset " + o.preset);
  for (const auto& a : o.sets) apply_study_override(s, a);
  return s;
}

// Which runs a recording left by an earlier session has finished.
std::set<std::string> finished_runs(const fs::path& recording) {
  std::set<std::string> done;
  if (!fs::exists(recording)) return done;
  collector::RecordingReader rec(recording.string());
  for (const auto& id : rec.run_ids())
    if (auto e = rec.run_end(id); e && e->reason != "interrupted") done.insert(id);
  return done;
}

}  // namespace

Command add_study(CLI::App& app) {
  auto o = std::make_shared<Options>();
  o->preset_opt = app.add_option("--preset", o->preset, "shipped study (--list-presets)")->capture_default_str();
  app.add_option("--config", o->config, "a study TOML file instead of a preset ([study], [sim...], [analyze], [binning])")
      ->excludes(o->preset_opt);
  app.add_option("--out", o->out, "directory for the recording, report.json, the plots, checkpoints and logs")
      ->capture_default_str();
  app.add_option("--set", o->sets, "override one [study] key: --set study.radii_d=[4,6,8] (repeatable)");
  app.add_option("--http", o->http, "serve the live page at HOST:PORT (PORT 0: any free port; off: none)")
      ->capture_default_str();
  app.add_flag("--list-keys", o->list_keys,
               "print every [study] key with the value this command line runs (bare: the quick-2d study) and its meaning");
  app.add_flag("--list-presets", o->list_presets, "print the shipped studies");
  app.add_flag("--print-config", o->print_config, "print the resolved study as TOML and exit");
  app.footer(
      "Default: the quick-2d study, the quick-2d silo at R = 4, 5, 6, 7, 8 d, each run stopped once v_z(0,0) and W\n"
      "have converged or after 1.5 s of discharge, as many at once as there are cores (about 5 min on 2 cores).\n"
      "Progress is redrawn in place on a terminal, and served as a page at --http. At the end it prints g lambda and\n"
      "k2 with their errors. Ctrl-C stops the sims (checkpointed), then the analyzer (which writes the report) and\n"
      "the collector; the same command again resumes the study. Exit status: 0 done; 2 some runs failed (the report has\n"
      "their fields so far, not ended); 130 interrupted; 1 no report, every run failed, or a stage kept dying.\n");
  return [o](Env& env) {
    if (o->list_keys) {
      print_study_keys(resolve(*o, std::nullopt));
      return 0;
    }
    if (o->list_presets) {
      for (const auto& n : study_preset_names()) {
        // the preset's first comment sentence: "# NAME: what it is. ..."
        std::string t = study_preset_text(n), what;
        for (std::size_t p = 0; p < t.size() && t.compare(p, 1, "#") == 0;) {
          const auto e = t.find('\n', p);
          what += (what.empty() ? "" : " ") + t.substr(p + 2, e - p - 2);
          p = e == std::string::npos ? t.size() : e + 1;
        }
        what = what.substr(what.find(": ") == std::string::npos ? 0 : what.find(": ") + 2);
        std::size_t end = what.find(". ");
        while (end != std::string::npos && end > 0 && what[end - 1] == '.') end = what.find(". ", end + 1);
        std::printf("%-13s %s\n", n.c_str(), what.substr(0, end == std::string::npos ? end : end + 1).c_str());
      }
      return 0;
    }
    const fs::path out(o->out);
    std::optional<StudySpec> stored;
    if (fs::exists(out / "study.toml")) {
      stored.emplace();
      apply_study_toml(*stored, read_text_file((out / "study.toml").string(), "--out"), (out / "study.toml").string());
    } else if (fs::exists(out / "recording.h5")) {
      throw std::invalid_argument(fmt::format("{}: holds a recording but no study.toml (not a study's directory); give "
                                              "another --out",
                                              out.string()));
    }
    StudySpec spec = resolve(*o, stored);
    const bool resuming = stored.has_value();
    if (resuming) {
      std::vector<std::string> changed;
      for (const auto& c : changed_keys(*stored, spec))
        if (c.rfind("study.parallel ", 0) != 0 && c.rfind("study.status_seconds ", 0) != 0) changed.push_back(c);
      if (!changed.empty())
        throw std::invalid_argument(fmt::format(
            "{}: holds a study with other settings ({}); run without --preset/--config to resume it (only "
            "study.parallel and study.status_seconds may change), or give another --out",
            out.string(), fmt::join(changed, ", ")));
    }
    validate(spec);
    if (o->print_config) {
      std::fputs(to_toml(spec).c_str(), stdout);
      return 0;
    }
    // what can still fail before anything is written: the HTTP address
    std::unique_ptr<HttpMonitor> http;
    if (o->http != "off") {
      try {
        http = std::make_unique<HttpMonitor>(out, o->http);
      } catch (const std::runtime_error& e) {
        // taken (another study?): any free port on the same address, or the first error
        try {
          http = std::make_unique<HttpMonitor>(out, o->http.substr(0, o->http.rfind(':')) + ":0");
        } catch (const std::runtime_error&) {
          throw e;
        }
        env.log.warn("study: --http {} is taken; serving on a free port instead", o->http);
      }
    }
    fs::create_directories(out / "logs");
    fs::create_directories(out / "checkpoints");
    if (!resuming) common::write_text_atomically(out / "study.toml", to_toml(spec));

    const unsigned cores = usable_cores();
    const int per_sim = spec.threads_per_sim > 0 ? spec.threads_per_sim : static_cast<int>(cores);
    const int parallel = spec.parallel > 0 ? spec.parallel : std::max(1, static_cast<int>(cores) / per_sim);
    const IpcFiles ipc{fmt::format("/tmp/siloflow-study-{}-", ::getpid())};
    const std::string listen = "ipc://" + ipc.base + "in", fields = "ipc://" + ipc.base + "fields",
                      requests = "ipc://" + ipc.base + "req";

    std::vector<RunSlot> runs;
    const auto done_before = finished_runs(out / "recording.h5");
    for (const auto& r : study_runs(spec)) {
      RunSlot s(r);
      if (done_before.count(r.id)) s.state = "done-before";
      s.restart = fs::exists(out / "checkpoints" / (r.id + ".h5"));
      runs.push_back(std::move(s));
    }
    const int nruns = static_cast<int>(runs.size());
    const auto todo = std::count_if(runs.begin(), runs.end(), [](auto& r) { return r.state == "queued"; });
    env.log.info("study {}: {} runs (R = {} d), {} at a time, up to {} s of discharge each; outputs in {}", spec.name,
                 nruns, fmt::join(spec.radii_d, ", "), parallel, spec.discharge_time, out.string());
    if (resuming)
      env.log.info("study {}: resuming: {} runs finished before, {} to run ({} from a checkpoint)", spec.name,
                   nruns - todo, todo,
                   std::count_if(runs.begin(), runs.end(), [](auto& r) { return r.state == "queued" && r.restart; }));

    if (http) env.log.info("study: live page at {} (report at {}report.json)", http->url(), http->url());

    // study.shared_fill: one packing, filled and settled once, that every run starting afresh begins from
    const fs::path packing = out / "packing.h5";
    if (spec.shared_fill && !fs::exists(packing) &&
        std::any_of(runs.begin(), runs.end(), [](auto& r) { return r.state == "queued" && !r.restart; })) {
      const fs::path part = out / "packing.part.h5";  // renamed once complete: a killed fill leaves no packing.h5
      const std::string log = (out / "logs/fill.log").string();
      env.log.info("study {}: filling and settling the shared packing ({} threads; progress in {})", spec.name, cores,
                   log);
      common::write_text_atomically(out / "status.json",
                             json{{"study", spec.name}, {"state", "filling"}, {"out", out.string()}}.dump(1));
      ChildProcess fill(fill_arguments(spec, part.string(), static_cast<int>(cores)), log);
      bool asked = false;
      while (fill.running()) {
        if (env.stop && !asked) fill.signal(SIGINT), asked = true;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
      if (asked) return 130;
      if (fill.status() != 0 || !fs::exists(part)) {
        env.log.error("study: the shared fill failed (exit status {}): {} (see {})", fill.status(), last_line(log), log);
        return 1;
      }
      fs::rename(part, packing);
      env.log.info("study {}: shared packing ready: {}", spec.name, packing.string());
    }

    Stage col{"collector",
              {"collect", "--listen", listen, "--fields", fields, "--requests", requests, "--record",
               (out / "recording.h5").string(), "--set", "collect.status_seconds=60"},
              (out / "logs/collect.log").string()};
    for (const auto& s : spec.collect_set) col.args.insert(col.args.end(), {"--set", s});
    Stage an{"analyzer",
             {"analyze", "--fields", fields, "--requests", requests, "--out", out.string(), "--exit-after-runs",
              std::to_string(nruns)},
             (out / "logs/analyze.log").string()};
    if (spec.stop_converged) an.args.push_back("--stop-converged");
    for (const auto& s : spec.analyze_set) an.args.insert(an.args.end(), {"--set", s});

    TerminalView view(::isatty(1));
    const auto t0 = Clock::now();
    bool interrupted = false;
    bool status_warned = false;
    auto write_status = [&](const char* state) {
      json j{{"study", spec.name},
             {"state", state},
             {"elapsed_s", since(t0)},
             {"out", out.string()},
             {"parallel", parallel},
             {"collector", {{"running", col.running()}, {"restarts", col.restarts}}},
             {"analyzer", {{"running", an.running()}, {"restarts", an.restarts}}}};
      json rs = json::array();
      for (const auto& r : runs)
        rs.push_back({{"run_id", r.run.id},
                      {"R_d", r.run.R_d},
                      {"state", r.state},
                      {"exit_status", r.exit_status >= 0 ? json(r.exit_status) : json(nullptr)},
                      {"resumed_from_checkpoint", r.restart && r.state != "queued" && r.state != "done-before"},
                      {"log", (out / "logs" / (r.run.id + ".log")).string()}});
      j["runs"] = rs;
      try {
        common::write_text_atomically(out / "status.json", j.dump(1));
      } catch (const std::exception& e) {  // only the views need it: say so once and go on
        if (!status_warned) env.log.warn("study: {} (the study goes on; only the live views miss it)", e.what());
        status_warned = true;
      }
    };
    // a log line breaks the in-place view: the next one starts below it
    auto note = [&](spdlog::level::level_enum lvl, const std::string& m) {
      env.log.log(lvl, "{}", m);
      view.detach();
    };

    col.start();
    if (!collector_answers(env.zmq, requests, 30, *col.p, env.stop)) {
      const bool stopped = env.stop;
      col.p->signal(SIGINT);
      if (col.p->wait(30) < 0) col.p->signal(SIGKILL);
      write_status("interrupted");
      if (stopped) return 130;
      env.log.error("study: the collector did not start (exit status {}): {} (see {})", col.p->status(),
                    last_line(col.log), col.log);
      return 1;
    }
    an.start();
    write_status("running");

    auto start_sim = [&](RunSlot& s) {
      const fs::path cp = out / "checkpoints" / (s.run.id + ".h5");
      s.restart = fs::exists(cp);
      const std::string init = spec.shared_fill ? packing.string() : std::string();
      s.p = std::make_unique<ChildProcess>(sim_arguments(spec, s.run, {listen, cp.string(), s.restart, init}),
                                           (out / "logs" / (s.run.id + ".log")).string());
      s.state = "running";
      note(spdlog::level::info, fmt::format("study: started run {} (R = {} d){}", s.run.id, s.run.R_d,
                                            s.restart ? ", continuing from its checkpoint" : ""));
    };
    // A stage that died unasked is started again (the collector resumes its recording; the analyzer asks it for
    // every run's fields), after 1, 2, 4, 8 s; more than 5 restarts in 10 minutes stop the study. An analyzer
    // that exited 0 has seen every run end (--exit-after-runs): it is done, not dead.
    auto keep_up = [&](Stage& st) {
      if (st.running() || (&st == &an && st.finished())) return true;
      if (st.pending && Clock::now() < st.next_start) return true;
      std::erase_if(st.recent, [](auto t) { return since(t) > 600; });
      if (st.recent.size() >= 5) {
        note(spdlog::level::err, fmt::format("study: the {} died 5 times in 10 minutes; stopping: {} (see {})",
                                             st.name, last_line(st.log), st.log));
        return false;
      }
      if (!st.pending) {  // first sight of this death
        const double wait = std::min(8.0, std::pow(2.0, static_cast<double>(st.recent.size())));
        note(spdlog::level::warn, fmt::format("study: the {} stopped (exit status {}); starting it again in {:g} s "
                                              "(see {})",
                                              st.name, st.p->status(), wait, st.log));
        st.next_start = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(wait));
        st.pending = true;
        return true;
      }
      ++st.restarts;
      st.recent.push_back(Clock::now());
      st.pending = false;
      st.start();
      return true;
    };

    int failed = 0;
    bool gave_up = false;
    auto interrupted_at = Clock::now();
    auto last_view = Clock::now() - std::chrono::hours(1), last_status = Clock::now();
    const double view_every = ::isatty(1) ? spec.status_seconds : std::max(spec.status_seconds, 15.0);
    for (;;) {
      if (interrupted && since(interrupted_at) > 120)
        for (auto& s : runs)
          if (s.p && s.p->running()) s.p->signal(SIGKILL);  // a sim that does not stop
      if ((env.stop || gave_up) && !interrupted) {
        interrupted = true;
        interrupted_at = Clock::now();
        note(spdlog::level::warn, "study: stopping the sims (they write a checkpoint; the same command resumes)");
        for (auto& s : runs)
          if (s.p) s.p->signal(SIGINT);
      }
      int running = 0;
      for (auto& s : runs) {
        if (!s.p || s.state != "running") continue;
        if (s.p->running()) {
          ++running;
          continue;
        }
        s.exit_status = s.p->status();
        if (s.exit_status == 0) {
          s.state = "finished";
          note(spdlog::level::info, fmt::format("study: run {} finished", s.run.id));
        } else if (s.exit_status == 130) {
          s.state = "interrupted";
          note(spdlog::level::warn, fmt::format("study: run {} was interrupted", s.run.id));
        } else {
          s.state = "failed";
          ++failed;
          note(spdlog::level::err,
               fmt::format("study: run {} failed (exit status {}); the others go on; see {}", s.run.id, s.exit_status,
                           s.p->log()));
        }
      }
      if (!interrupted) {
        if (!keep_up(col) || !keep_up(an)) gave_up = true;
        for (auto& s : runs)
          if (s.state == "queued" && running < parallel && !gave_up) start_sim(s), ++running;
      }
      const bool all_done =
          std::none_of(runs.begin(), runs.end(), [](auto& s) { return s.state == "queued" || s.state == "running"; });
      if (all_done || (interrupted && running == 0)) break;
      const bool show = since(last_view) >= view_every;  // the view reads status.json: fresh first
      if (show || since(last_status) >= 1) write_status("running"), last_status = Clock::now();
      if (show) view.show(study_view(out)), last_view = Clock::now();
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    // The analyzer exits by itself once every run has ended; a run that failed never ends, and after a Ctrl-C
    // the queued ones never start: then it is told to stop (it writes the report and the plots).
    write_status(interrupted ? "stopping" : "finishing");
    const auto finishing = Clock::now();
    bool told = false;
    while (an.running()) {
      if (!told && (interrupted || env.stop || failed > 0 || since(finishing) > 15)) {
        note(spdlog::level::info, "study: stopping the analyzer (it writes the report and the plots)");
        an.p->signal(SIGINT);
        told = true;
      }
      if (since(finishing) > 300) an.p->signal(SIGKILL);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    col.p->signal(SIGINT);
    if (col.p->wait(60) < 0) col.p->signal(SIGKILL);
    write_status(interrupted ? "interrupted" : "finished");
    view.show(study_view(out));

    const auto r = read_json_file(out / "report.json");
    if (!r) {
      env.log.error("study: no report was written; see {}", an.log);
      return 1;
    }
    std::printf("\nstudy %s: %d runs, %d failed%s\n", spec.name.c_str(), nruns, failed,
                gave_up       ? " (stopped: a stage kept dying; see the logs, then run the same command to resume)"
                : interrupted ? " (interrupted: run the same command again to resume)"
                              : "");
    std::printf("  g lambda = %s m/s^2\n  k2       = %s\n", plus_minus(*r, "g_lambda").c_str(),
                plus_minus(*r, "k2", "{:.3f}").c_str());
    for (const auto& n : (*r)["notes"]) std::printf("  note: %s\n", n.get<std::string>().c_str());
    std::printf("  report: %s, plots: %s/*.png, recording: %s\n", (out / "report.json").c_str(), out.c_str(),
                (out / "recording.h5").c_str());
    if (gave_up) return 1;
    if (interrupted) return 130;
    if (failed == nruns) return 1;
    return failed > 0 ? 2 : 0;
  };
}

}  // namespace siloflow::app
