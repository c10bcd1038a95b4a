#include "siloflow/study/supervisor.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <sched.h>
#include <spdlog/logger.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>
#include <zmq.hpp>

#include "siloflow/collector/recording.hpp"
#include "siloflow/common/atomic_file.hpp"
#include "siloflow/common/text_file.hpp"
#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/zmq_io.hpp"
#include "siloflow/study/child_process.hpp"
#include "siloflow/study/monitor.hpp"

namespace siloflow::study {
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
  proto::connect_endpoint(s, ep, "");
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

// OUT/logs, OUT/checkpoints, OUT/progress: made, or named with what is wrong (a raw
// "filesystem error: cannot create directories: Not a directory" named no fix).
void make_directory(const fs::path& p) {
  std::error_code ec;
  if (fs::exists(p, ec) && !fs::is_directory(p, ec))
    throw std::runtime_error(p.string() + ": not a directory (the study keeps its " + p.filename().string() +
                             " there): move it aside and run the study again");
  fs::create_directories(p, ec);
  if (ec) throw std::runtime_error(p.string() + ": cannot make the directory (" + ec.message() + ")");
}

// The cores this process may run on (its affinity mask: a Slurm cpuset, taskset).
unsigned usable_cores() {
  cpu_set_t set;
  if (::sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1u, std::thread::hardware_concurrency());
}

// The study's own ipc sockets: private://study-RANDOM-{in,fields,req}, in the user's
// private directory (0700, as the default endpoints; proto::resolve_endpoint), under a
// name no other user can guess (a predictable /tmp path could be taken first, which
// stopped every study from starting, or, open to others, let them announce runs into the
// study's recording). Removed on every way out.
struct IpcFiles {
  std::string base = "private://study-" + proto::make_run_token().substr(0, 16) + "-";
  std::string endpoint(const char* what) const { return base + what; }
  ~IpcFiles() {
    std::error_code ec;
    for (const char* s : {"in", "fields", "req"}) {
      try {
        fs::remove(proto::resolve_endpoint(endpoint(s), false).substr(6), ec);
      } catch (const std::exception&) {}  // a directory that is no longer ours holds nothing of ours
    }
  }
};

// A collector or analyzer: restarted (same arguments) when it dies unasked.
struct Stage {
  Stage(std::string n, std::vector<std::string> a, std::string l)
      : name(std::move(n)), args(std::move(a)), log(std::move(l)) {}
  std::string name;
  std::vector<std::string> args;
  std::string log;
  std::unique_ptr<ChildProcess> p;
  int restarts = 0;
  std::vector<Clock::time_point> recent;  // restarts in the last 10 minutes
  bool pending = false;                   // died; to be started again at next_start
  Clock::time_point next_start{};         // back-off: 1, 2, 4, 8 s between restarts
  Clock::time_point started{};
  void start() { p = std::make_unique<ChildProcess>(args, log), started = Clock::now(); }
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

// The runs a recording left by an earlier session holds, and which of them it has finished.
struct RecordedRuns {
  std::set<std::string> all, finished;
};
RecordedRuns recorded_runs(const fs::path& recording) {
  RecordedRuns r;
  if (!fs::exists(recording)) return r;
  collector::RecordingReader rec(recording.string());
  for (const auto& id : rec.run_ids()) {
    r.all.insert(id);
    if (auto e = rec.run_end(id); e && e->reason != "interrupted") r.finished.insert(id);
  }
  return r;
}

// The live page at `address`; if that is taken (another study?), any free port on
// the same host; if that fails too, the first error.
std::unique_ptr<HttpMonitor> open_http(const fs::path& out, const std::string& address, spdlog::logger& log) {
  if (address == "off") return nullptr;
  std::unique_ptr<HttpMonitor> h;
  try {
    h = std::make_unique<HttpMonitor>(out, address);
  } catch (const std::runtime_error& e) {
    try {
      h = std::make_unique<HttpMonitor>(out, address.substr(0, address.rfind(':')) + ":0");
      log.warn("study: --http {} is taken; serving on a free port instead", address);
    } catch (const std::runtime_error&) { throw e; }
  }
  if (!h->local())
    log.warn(
        "study: --http {} listens beyond this machine: anyone who can reach it reads the study (no password, "
        "no encryption); use 127.0.0.1 and an ssh tunnel unless that is what you want",
        address);
  return h;
}

// One study, run once: the object behind run_study. Its steps in order: the runs'
// plan (what ran before), the shared fill, the collector and analyzer, the loop
// that keeps `parallel` sims running and the stages alive, the orderly stop
// (sims, analyzer, collector), the summary.
class Supervisor {
 public:
  Supervisor(const StudySpec& spec, const SupervisorOptions& o, spdlog::logger& log, zmq::context_t& zmq,
             const std::atomic<bool>& stop)
      : spec_(spec),
        out_(o.out),
        resuming_(o.resuming),
        log_(log),
        zmq_(zmq),
        stop_(stop),
        cores_(usable_cores()),
        listen_(ipc_.endpoint("in")),
        fields_(ipc_.endpoint("fields")),
        requests_(ipc_.endpoint("req")),
        col_{"collector",
             {"collect", "--listen", listen_, "--fields", fields_, "--requests", requests_, "--record",
              (out_ / "recording.h5").string(), "--set", "collect.status_seconds=60"},
             (out_ / "logs/collect.log").string()},
        an_{"analyzer",
            {"analyze", "--fields", fields_, "--requests", requests_, "--out", out_.string(), "--exit-after-runs",
             std::to_string(study_runs(spec).size())},
            (out_ / "logs/analyze.log").string()},
        view_(::isatty(1)) {
    const int per_sim = is_external(spec_)          ? spec_.external.mpi_ranks
                        : spec_.threads_per_sim > 0 ? spec_.threads_per_sim
                                                    : static_cast<int>(cores_);
    parallel_ = spec_.parallel > 0 ? spec_.parallel : std::max(1, static_cast<int>(cores_) / per_sim);
    for (const auto& s : spec_.collect_set) col_.args.insert(col_.args.end(), {"--set", s});
    if (spec_.stop_converged)
      an_.args.insert(an_.args.end(),
                      {"--stop-converged", "--control-key", (out_ / "recording.h5.control-key").string()});
    for (const auto& s : spec_.analyze_set) an_.args.insert(an_.args.end(), {"--set", s});
  }

  int run(const std::string& http_address) {
    // what can still fail before anything is written: the HTTP address
    const auto http = open_http(out_, http_address, log_);
    for (const char* sub : {"logs", "checkpoints", "progress"}) make_directory(out_ / sub);
    // Open MPI refuses to run as root unless told (containers, CI); other launchers ignore these
    if (is_external(spec_) && spec_.external.mpi_ranks > 1 && ::geteuid() == 0) {
      ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 0);
      ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 0);
    }
    if (!resuming_) common::write_text_atomically(out_ / "study.toml", to_toml(spec_));
    plan_runs();
    if (http) log_.info("study: live page at {} (report at {}report.json)", http->url(), http->url());
    if (const auto status = fill_shared_packing()) return *status;
    if (const auto status = start_collector()) return *status;
    an_.start();
    write_status("running");
    supervise();
    stop_stages();
    return summarize();
  }

 private:
  void plan_runs() {
    const auto before = recorded_runs(out_ / "recording.h5");
    for (const auto& r : study_runs(spec_)) {
      RunSlot s(r);
      if (before.finished.count(r.id)) s.state = "done-before";
      const fs::path cp = out_ / "checkpoints" / (r.id + ".h5");
      s.restart = !is_external(spec_) && fs::exists(cp);
      if (s.state == "queued" && !is_external(spec_) && !s.restart && before.all.count(r.id)) {
        // its sim writes a checkpoint as the run starts: only a removed one leaves the run
        // in the recording without one, and a fresh sim's token would be refused
        s.state = "failed";
        ++failed_;
        log_.error(
            "study: run {} cannot be continued: the recording holds its first snapshots but its checkpoint {} is "
            "gone (put it back, or run the study in a new directory); the other runs go on",
            r.id, cp.string());
      }
      runs_.push_back(std::move(s));
    }
    const auto todo = std::count_if(runs_.begin(), runs_.end(), [](auto& r) { return r.state == "queued"; });
    log_.info("study {}: {} runs (R = {} d), {} at a time, up to {} s of discharge each; outputs in {}", spec_.name,
              runs_.size(), fmt::join(spec_.radii_d, ", "), parallel_, spec_.discharge_time, out_.string());
    if (resuming_)
      log_.info("study {}: resuming: {} runs finished before, {} to run ({} from a checkpoint)", spec_.name,
                static_cast<std::int64_t>(runs_.size()) - todo, todo,
                std::count_if(runs_.begin(), runs_.end(), [](auto& r) { return r.state == "queued" && r.restart; }));
  }

  // study.shared_fill: one packing, filled and settled once, that every run starting
  // afresh begins from. An exit status when the study cannot go on.
  std::optional<int> fill_shared_packing() {
    const fs::path packing = out_ / "packing.h5";
    if (!spec_.shared_fill || fs::exists(packing) ||
        std::none_of(runs_.begin(), runs_.end(), [](auto& r) { return r.state == "queued" && !r.restart; }))
      return std::nullopt;
    const fs::path part = out_ / "packing.part.h5";  // renamed once complete: a killed fill leaves no packing.h5
    const std::string log = (out_ / "logs/fill.log").string();
    log_.info("study {}: filling and settling the shared packing ({} threads; progress in {})", spec_.name, cores_,
              log);
    const fs::path progress = out_ / "progress" / "fill.json";
    fs::remove(progress);
    auto status = [&] {
      const std::string doing = activity_text(progress);
      common::write_text_atomically(out_ / "status.json", json{{"study", spec_.name},
                                                               {"state", "filling"},
                                                               {"activity", doing.empty() ? "fill" : "fill: " + doing},
                                                               {"elapsed_s", since(t0_)},
                                                               {"out", out_.string()}}
                                                              .dump(1));
    };
    status();
    ChildProcess fill(fill_arguments(spec_, part.string(), static_cast<int>(cores_), progress.string()), log);
    bool asked = false;
    auto last = Clock::now();
    while (fill.running()) {
      if (stop_ && !asked) fill.signal(SIGINT), asked = true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      if (since(last) >= 2) status(), last = Clock::now();
    }
    if (asked) return 130;
    if (fill.status() != 0 || !fs::exists(part)) {
      log_.error("study: the shared fill failed (exit status {}): {} (see {})", fill.status(), last_line(log), log);
      return 1;
    }
    fs::rename(part, packing);
    log_.info("study {}: shared packing ready: {}", spec_.name, packing.string());
    return std::nullopt;
  }

  std::optional<int> start_collector() {
    col_.start();
    if (collector_answers(zmq_, requests_, 30, *col_.p, stop_)) return std::nullopt;
    const bool stopped = stop_;
    col_.p->signal(SIGINT);
    if (col_.p->wait(30) < 0) col_.p->signal(SIGKILL);
    write_status("interrupted");
    if (stopped) return 130;
    log_.error("study: the collector did not start (exit status {}): {} (see {})", col_.p->status(),
               last_line(col_.log), col_.log);
    return 1;
  }

  void write_status(const char* state) {
    json j{{"study", spec_.name},
           {"state", state},
           {"elapsed_s", since(t0_)},
           {"out", out_.string()},
           {"parallel", parallel_},
           {"collector", {{"running", col_.running()}, {"restarts", col_.restarts}}},
           {"analyzer", {{"running", an_.running()}, {"restarts", an_.restarts}}}};
    json rs = json::array();
    for (const auto& r : runs_)
      rs.push_back({{"run_id", r.run.id},
                    {"R_d", r.run.R_d},
                    {"state", r.state},
                    {"exit_status", r.exit_status >= 0 ? json(r.exit_status) : json(nullptr)},
                    {"resumed_from_checkpoint", r.restart && r.state != "queued" && r.state != "done-before"},
                    {"activity", r.state == "running" ? activity_text(progress_of(r.run.id)) : std::string()},
                    {"log", (out_ / "logs" / (r.run.id + ".log")).string()}});
    j["runs"] = rs;
    try {
      common::write_text_atomically(out_ / "status.json", j.dump(1));
    } catch (const std::exception& e) {  // only the views need it: say so once and go on
      if (!status_warned_) log_.warn("study: {} (the study goes on; only the live views miss it)", e.what());
      status_warned_ = true;
    }
  }

  fs::path progress_of(const std::string& run_id) const { return out_ / "progress" / (run_id + ".json"); }

  // a log line breaks the in-place view: the next one starts below it
  void note(spdlog::level::level_enum lvl, const std::string& m) {
    log_.log(lvl, "{}", m);
    view_.detach();
  }

  void start_sim(RunSlot& s) {
    const std::string log = (out_ / "logs" / (s.run.id + ".log")).string();
    std::error_code ec;
    fs::remove(progress_of(s.run.id), ec);  // an earlier attempt's
    if (is_external(spec_)) {               // `siloflow attach` runs the engine in OUT/runs/ID and follows its dump
      const fs::path dir = out_ / "runs" / s.run.id;
      prepare_external_run(spec_, s.run, dir);
      s.restart = false;
      s.p = std::make_unique<ChildProcess>(attach_arguments(spec_, s.run, listen_, dir, progress_of(s.run.id).string()),
                                           log);
      s.state = "running";
      note(spdlog::level::info, fmt::format("study: started run {} (R = {} d): {} in {} (its output in {})", s.run.id,
                                            s.run.R_d, spec_.engine, dir.string(), (dir / "engine.log").string()));
      return;
    }
    const fs::path cp = out_ / "checkpoints" / (s.run.id + ".h5");
    s.restart = fs::exists(cp);
    const std::string init = spec_.shared_fill ? (out_ / "packing.h5").string() : std::string();
    s.p = std::make_unique<ChildProcess>(
        sim_arguments(spec_, s.run, {listen_, cp.string(), s.restart, init, progress_of(s.run.id).string()}), log);
    s.state = "running";
    note(spdlog::level::info, fmt::format("study: started run {} (R = {} d){}", s.run.id, s.run.R_d,
                                          s.restart ? ", continuing from its checkpoint" : ""));
  }

  // A stage that died unasked is started again (the collector resumes its recording; the analyzer asks it for
  // every run's fields), after 1, 2, 4, 8 s; more than 5 restarts in 10 minutes stop the study (false). An
  // analyzer that exited 0 has seen every run end (--exit-after-runs): it is done, not dead.
  bool keep_up(Stage& st) {
    if (st.running() || (&st == &an_ && st.finished())) return true;
    if (st.pending && Clock::now() < st.next_start) return true;
    std::erase_if(st.recent, [](auto t) { return since(t) > 600; });
    if (st.recent.size() >= 5) {
      note(spdlog::level::err, fmt::format("study: the {} died 5 times in 10 minutes; stopping: {} (see {})", st.name,
                                           last_line(st.log), st.log));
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
  }

  // The sims that ended since the last look get their state; returns how many still run.
  int reap_sims() {
    int running = 0;
    for (auto& s : runs_) {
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
        ++failed_;
        note(spdlog::level::err, fmt::format("study: run {} failed (exit status {}); the others go on; see {}",
                                             s.run.id, s.exit_status, s.p->log()));
      }
    }
    return running;
  }

  // Until every run has ended (or, after Ctrl-C or a stage that kept dying, every sim
  // has stopped): sims started as slots free up, stages kept alive, the views redrawn.
  void supervise() {
    auto interrupted_at = Clock::now();
    auto last_view = Clock::now() - std::chrono::hours(1), last_status = Clock::now();
    const double view_every = ::isatty(1) ? spec_.status_seconds : std::max(spec_.status_seconds, 15.0);
    for (;;) {
      if (interrupted_ && since(interrupted_at) > 120)
        for (auto& s : runs_)
          if (s.p && s.p->running()) s.p->signal(SIGKILL);  // a sim that does not stop
      if ((stop_ || gave_up_) && !interrupted_) {
        interrupted_ = true;
        interrupted_at = Clock::now();
        note(spdlog::level::warn, "study: stopping the sims (they write a checkpoint; the same command resumes)");
        for (auto& s : runs_)
          if (s.p) s.p->signal(SIGINT);
      }
      int running = reap_sims();
      if (!interrupted_) {
        if (!keep_up(col_) || !keep_up(an_)) gave_up_ = true;
        for (auto& s : runs_)
          if (s.state == "queued" && running < parallel_ && !gave_up_) start_sim(s), ++running;
      }
      const bool all_done =
          std::none_of(runs_.begin(), runs_.end(), [](auto& s) { return s.state == "queued" || s.state == "running"; });
      if (all_done || (interrupted_ && running == 0)) break;
      const bool show = since(last_view) >= view_every;  // the view reads status.json: fresh first
      if (show || since(last_status) >= 1) write_status("running"), last_status = Clock::now();
      if (show) view_.show(study_view(out_)), last_view = Clock::now();
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }

  // The analyzer exits by itself once every run has ended; a run that failed never ends, and after a Ctrl-C
  // the queued ones never start: then it is told to stop (it writes the report and the plots). Then the collector.
  // One told because a run failed has had 3 s first to hear the collector's runs (a resumed study whose
  // runs were all done or lost starts it and stops it at once: its report would hold none of them).
  void stop_stages() {
    write_status(interrupted_ ? "stopping" : "finishing");
    const auto finishing = Clock::now();
    bool told = false;
    while (an_.running()) {
      if (!told && (interrupted_ || stop_ || (failed_ > 0 && since(an_.started) > 3) || since(finishing) > 15)) {
        note(spdlog::level::info, "study: stopping the analyzer (it writes the report and the plots)");
        an_.p->signal(SIGINT);
        told = true;
      }
      if (since(finishing) > 300) an_.p->signal(SIGKILL);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    col_.p->signal(SIGINT);
    if (col_.p->wait(60) < 0) col_.p->signal(SIGKILL);
    write_status(interrupted_ ? "interrupted" : "finished");
    view_.show(study_view(out_));
  }

  int summarize() {
    const auto r = read_json_file(out_ / "report.json");
    if (!r) {
      log_.error("study: no report was written; see {}", an_.log);
      return 1;
    }
    const int nruns = static_cast<int>(runs_.size());
    std::printf("\nstudy %s: %d runs, %d failed%s\n", spec_.name.c_str(), nruns, failed_,
                gave_up_       ? " (stopped: a stage kept dying; see the logs, then run the same command to resume)"
                : interrupted_ ? " (interrupted: run the same command again to resume)"
                               : "");
    std::printf("  g lambda = %s m/s^2\n  k2       = %s\n", plus_minus(*r, "g_lambda").c_str(),
                plus_minus(*r, "k2", "{:.3f}").c_str());
    for (const auto& n : (*r)["notes"]) std::printf("  note: %s\n", n.get<std::string>().c_str());
    std::printf("  report: %s, plots: %s/*.png, recording: %s\n", (out_ / "report.json").c_str(), out_.c_str(),
                (out_ / "recording.h5").c_str());
    if (gave_up_) return 1;
    if (interrupted_) return 130;
    if (failed_ == nruns) return 1;
    return failed_ > 0 ? 2 : 0;
  }

  const StudySpec& spec_;
  const fs::path out_;
  const bool resuming_;
  spdlog::logger& log_;
  zmq::context_t& zmq_;
  const std::atomic<bool>& stop_;
  const unsigned cores_;
  int parallel_ = 1;
  const IpcFiles ipc_;
  const std::string listen_, fields_, requests_;
  std::vector<RunSlot> runs_;
  Stage col_, an_;
  TerminalView view_;
  const Clock::time_point t0_ = Clock::now();
  bool interrupted_ = false, gave_up_ = false, status_warned_ = false;
  int failed_ = 0;
};

}  // namespace

std::optional<StudySpec> stored_study(const fs::path& out) {
  if (fs::exists(out / "study.toml")) {
    StudySpec s;
    apply_study_toml(s, common::read_text_file((out / "study.toml").string(), "--out"), (out / "study.toml").string());
    return s;
  }
  if (fs::exists(out / "recording.h5"))
    throw std::invalid_argument(fmt::format(
        "{}: holds a recording but no study.toml (not a study's directory); give another --out", out.string()));
  return std::nullopt;
}

void check_resumable(const StudySpec& stored, const StudySpec& spec, const fs::path& out) {
  std::vector<std::string> changed;
  for (const auto& c : changed_keys(stored, spec))
    if (c.rfind("study.parallel ", 0) != 0 && c.rfind("study.status_seconds ", 0) != 0) changed.push_back(c);
  if (!changed.empty())
    throw std::invalid_argument(
        fmt::format("{}: holds a study with other settings ({}); run without --preset/--config to resume it (only "
                    "study.parallel and study.status_seconds may change), or give another --out",
                    out.string(), fmt::join(changed, ", ")));
}

int run_study(const StudySpec& spec, const SupervisorOptions& o, spdlog::logger& log, zmq::context_t& zmq,
              const std::atomic<bool>& stop) {
  return Supervisor(spec, o, log, zmq, stop).run(o.http);
}

}  // namespace siloflow::study
