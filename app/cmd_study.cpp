// `siloflow study`: a whole study (several aperture radii) through the real
// pipeline. It starts one collector, one analyzer and one sim per radius as
// separate processes of this binary, runs as many sims at once as the machine
// has cores, and leaves the recording, report.json, fields.json and the plots in
// OUT. The stages talk over ipc sockets in /tmp; their logs are in OUT/logs.
#include <spdlog/logger.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>
#include <zmq.hpp>

#include "child_process.hpp"
#include "commands.hpp"
#include "list_keys.hpp"
#include "text_file.hpp"
#include "siloflow/collector/key_table.hpp"
#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/zmq_io.hpp"

namespace siloflow::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct StudySpec {
  std::string name = "study";            // run ids are NAME-R<R/d>
  std::string sim_preset = "quick-2d";   // the sim preset every run starts from
  std::string sim_config;                // or a sim TOML file (instead of the preset)
  std::vector<double> radii_d{4, 5, 6, 7, 8};
  double discharge_time = 1.5;           // [s] each run's time limit after the aperture opens
  int parallel = 0;                      // sims at once; 0 = cores / threads_per_sim
  int threads_per_sim = 1;
  bool stop_converged = true;            // stop a run once its estimates have converged
  double status_seconds = 10;            // wall seconds between progress lines
  std::vector<std::string> sim_set, collect_set, analyze_set;  // extra key=value for each stage
};

using collector::config_key;
using S = StudySpec;
const std::vector<collector::ConfigKey<S>>& study_keys() {
  static const std::vector<collector::ConfigKey<S>> k{
      config_key<S>("study.name", "-", "run ids are NAME-R<R/d>", [](S& s) -> auto& { return s.name; }),
      config_key<S>("study.sim_preset", "-", "sim preset every run starts from (siloflow sim --list-presets)", [](S& s) -> auto& { return s.sim_preset; }),
      config_key<S>("study.sim_config", "-", "sim TOML file to start from instead of the preset", [](S& s) -> auto& { return s.sim_config; }),
      config_key<S>("study.radii_d", "d", "aperture radii, one run each", [](S& s) -> auto& { return s.radii_d; }),
      config_key<S>("study.discharge_time", "s", "each run's simulated time limit after the aperture opens", [](S& s) -> auto& { return s.discharge_time; }),
      config_key<S>("study.parallel", "-", "sims at once; 0 = cores / threads_per_sim", [](S& s) -> auto& { return s.parallel; }),
      config_key<S>("study.threads_per_sim", "-", "OpenMP threads of each sim", [](S& s) -> auto& { return s.threads_per_sim; }),
      config_key<S>("study.stop_converged", "-", "stop a run once its estimates reach the precision asked for (analyze.*_err)", [](S& s) -> auto& { return s.stop_converged; }),
      config_key<S>("study.status_seconds", "s", "wall seconds between progress lines", [](S& s) -> auto& { return s.status_seconds; }),
      config_key<S>("study.sim_set", "-", "extra sim keys, [\"key=value\", ...]", [](S& s) -> auto& { return s.sim_set; }),
      config_key<S>("study.collect_set", "-", "extra collector keys", [](S& s) -> auto& { return s.collect_set; }),
      config_key<S>("study.analyze_set", "-", "extra analyzer keys", [](S& s) -> auto& { return s.analyze_set; }),
  };
  return k;
}

void validate(const StudySpec& s) {
  auto bad = [](const std::string& m) { throw std::invalid_argument(m); };
  if (s.radii_d.empty()) bad("study.radii_d = []: must list at least one radius");
  for (double r : s.radii_d)
    if (!(r > 0)) bad(fmt::format("study.radii_d: {} must be > 0", r));
  if (!(s.discharge_time > 0)) bad(fmt::format("study.discharge_time = {}: must be > 0", s.discharge_time));
  if (s.parallel < 0) bad(fmt::format("study.parallel = {}: must be >= 0", s.parallel));
  if (s.threads_per_sim < 1) bad(fmt::format("study.threads_per_sim = {}: must be >= 1", s.threads_per_sim));
}

std::string radius_tag(double r) { return fmt::format("{:g}", r); }

bool collector_answers(zmq::context_t& ctx, const std::string& ep, double seconds) {
  zmq::socket_t s(ctx, zmq::socket_type::dealer);
  s.set(zmq::sockopt::linger, 0);
  s.connect(ep);
  proto::send(s, proto::body_message(proto::Kind::field_request, "", ""), true);
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  while (Clock::now() < end) {
    zmq::pollitem_t it{s.handle(), 0, ZMQ_POLLIN, 0};
    if (proto::poll(&it, 1, std::chrono::milliseconds(100)) <= 0) continue;
    proto::Received r;
    while (proto::receive(s, r, false, true))
      if (r.ok() && r.message().kind == proto::Kind::field_request_end) return true;
  }
  return false;
}

std::optional<nlohmann::json> read_report(const fs::path& p) {
  std::ifstream in(p);
  if (!in) return std::nullopt;
  try {
    return nlohmann::json::parse(in);
  } catch (...) {
    return std::nullopt;
  }
}

std::string pm(const nlohmann::json& j, const char* key, const char* f = "{:.4g}") {
  const auto& v = j.value(key, nlohmann::json());
  const auto& e = j.value(std::string(key) + "_err", nlohmann::json());
  if (!v.is_number()) return "n/a";
  if (!e.is_number()) return fmt::format(fmt::runtime(f), v.get<double>());
  return fmt::format(fmt::runtime(std::string(f) + " +- {:.2g}"), v.get<double>(), e.get<double>());
}

// Waits for a child to end, up to `seconds`; true if it did.
bool wait_for(ChildProcess& c, double seconds) {
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  while (c.running() && Clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  return !c.running();
}

struct StudyOptions {
  StudySpec spec;
  std::string out = "siloflow-study", config;
  std::vector<std::string> sets;
  bool list_keys = false;
};

}  // namespace

Command add_study(CLI::App& app) {
  auto o = std::make_shared<StudyOptions>();
  app.add_option("--out", o->out, "directory for the recording, report.json, the plots and the logs")
      ->capture_default_str();
  app.add_option("--preset", o->spec.sim_preset, "sim preset every run starts from")->capture_default_str();
  app.add_option("--config", o->config, "TOML file with [study] keys (--list-keys)");
  app.add_option("--set", o->sets, "override one key: --set study.radii_d=[4,6,8] (repeatable)");
  app.add_flag("--list-keys", o->list_keys, "print every [study] key with its default and meaning");
  app.footer(
      "Default: the quick-2d sim at R = 4, 5, 6, 7, 8 d, up to 1.5 s of discharge each, as many at once as there are\n"
      "cores. Prints progress every study.status_seconds and, at the end, g lambda and k2 with their errors.\n"
      "Ctrl-C stops the sims, then the analyzer (which writes the report) and the collector.\n");
  return [o](Env& env) {
    if (o->list_keys) {
      print_keys(study_keys(), StudySpec{});
      return 0;
    }
    StudySpec spec = o->spec;
    if (!o->config.empty()) collector::apply_toml(study_keys(), spec, read_text_file(o->config), o->config);
    for (const auto& a : o->sets) collector::apply_override(study_keys(), spec, a);
    validate(spec);
    const fs::path out(o->out);
    if (fs::exists(out / "recording.h5"))
      throw std::invalid_argument(fmt::format(
          "{}: a study was already run there (its recording is kept); give another --out, or move it away",
          (out / "recording.h5").string()));
    fs::create_directories(out / "logs");
    const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
    const int parallel = spec.parallel > 0 ? spec.parallel : std::max(1, static_cast<int>(cores) / spec.threads_per_sim);
    const std::string base = fmt::format("ipc:///tmp/siloflow-study-{}-", ::getpid());
    const std::string listen = base + "in", fields = base + "fields", requests = base + "req";
    const int nruns = static_cast<int>(spec.radii_d.size());
    env.log.info("study {}: {} runs (R = {} d), {} at a time, {} s of discharge each; outputs in {}", spec.name, nruns,
                 fmt::join(spec.radii_d, ", "), parallel, spec.discharge_time, out.string());

    std::vector<std::string> cargs{"collect", "--listen", listen, "--fields", fields, "--requests", requests,
                                   "--record", (out / "recording.h5").string(), "--set", "collect.status_seconds=60"};
    for (const auto& s : spec.collect_set) cargs.insert(cargs.end(), {"--set", s});
    ChildProcess col(cargs, (out / "logs/collect.log").string());
    if (!collector_answers(env.zmq, requests, 30)) {
      env.log.error("study: the collector did not start; see {}", col.log());
      return 1;
    }
    std::vector<std::string> aargs{"analyze", "--fields", fields, "--requests", requests, "--out", out.string(),
                                   "--exit-after-runs", std::to_string(nruns)};
    if (spec.stop_converged) aargs.push_back("--stop-converged");
    for (const auto& s : spec.analyze_set) aargs.insert(aargs.end(), {"--set", s});
    ChildProcess an(aargs, (out / "logs/analyze.log").string());

    struct Sim {
      double R_d;
      std::string id;
      std::unique_ptr<ChildProcess> p;
      bool reported = false;
    };
    std::vector<Sim> sims;
    for (double r : spec.radii_d) sims.push_back({r, spec.name + "-R" + radius_tag(r), nullptr});
    auto start_sim = [&](Sim& s) {
      std::vector<std::string> a{"sim"};
      if (!spec.sim_config.empty()) a.insert(a.end(), {"--config", spec.sim_config});
      else a.insert(a.end(), {"--preset", spec.sim_preset});
      for (const auto& kv : std::vector<std::string>{
               "geometry.aperture_radius_d=" + fmt::format("{:.17g}", s.R_d),
               "run.discharge_time=" + fmt::format("{:.17g}", spec.discharge_time),
               "run.threads=" + std::to_string(spec.threads_per_sim), "stream.endpoint=" + listen,
               "stream.run_id=" + s.id, "stream.connect_timeout=30"})
        a.insert(a.end(), {"--set", kv});
      for (const auto& kv : spec.sim_set) a.insert(a.end(), {"--set", kv});
      s.p = std::make_unique<ChildProcess>(a, (out / "logs" / (s.id + ".log")).string());
      env.log.info("study: started run {} (R = {} d)", s.id, s.R_d);
    };

    auto t0 = Clock::now(), last_status = Clock::now();
    int failed = 0;
    bool interrupted = false;
    for (;;) {
      if (env.stop && !interrupted) {
        interrupted = true;
        env.log.warn("study: stopping the sims (the analyzer then writes the report)");
        for (auto& s : sims)
          if (s.p) s.p->signal(SIGINT);
      }
      int running = 0, done = 0;
      for (auto& s : sims) {
        if (!s.p) continue;
        if (s.p->running()) {
          ++running;
          continue;
        }
        ++done;
        if (!s.reported) {
          s.reported = true;
          const int st = s.p->status();
          if (st == 0) env.log.info("study: run {} finished", s.id);
          else if (st == 130) env.log.warn("study: run {} was interrupted", s.id);
          else ++failed, env.log.error("study: run {} failed (exit status {}); the others go on; see {}", s.id, st, s.p->log());
        }
      }
      if (!interrupted)
        for (auto& s : sims)
          if (!s.p && running < parallel) start_sim(s), ++running;
      if (!interrupted && !an.running()) {
        env.log.error("study: the analyzer stopped (exit status {}); see {}", an.status(), an.log());
        break;
      }
      const bool all_done = std::all_of(sims.begin(), sims.end(), [](auto& s) { return s.p && !s.p->running(); });
      if (all_done || (interrupted && running == 0)) break;
      if (spec.status_seconds > 0 && std::chrono::duration<double>(Clock::now() - last_status).count() >= spec.status_seconds) {
        last_status = Clock::now();
        const double el = std::chrono::duration<double>(Clock::now() - t0).count();
        std::string line = fmt::format("study: {:.0f} s, runs {} done, {} running, {} queued", el, done, running,
                                       nruns - done - running);
        if (auto r = read_report(out / "report.json")) {
          for (const auto& run : (*r)["runs"])
            line += fmt::format("\n  {:<20} {:>5} snapshots  v_z(0,0) = {} m/s  W = {} kg/s  {}", run.value("run_id", ""),
                                run.value("snapshots", 0), pm(run, "v0"), pm(run, "W", "{:.3e}"),
                                run.value("converged", false) ? "converged" : "");
          line += fmt::format("\n  g lambda = {} m/s^2, k2 = {}", pm(*r, "g_lambda"), pm(*r, "k2", "{:.3f}"));
        }
        std::printf("%s\n", line.c_str());
        std::fflush(stdout);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    // the analyzer exits once every run has ended; runs that failed never end
    if (!wait_for(an, 10)) an.signal(SIGINT);
    if (!wait_for(an, 300)) an.signal(SIGKILL);
    col.signal(SIGINT);
    if (!wait_for(col, 60)) col.signal(SIGKILL);
    for (const char* s : {"in", "fields", "req"}) fs::remove(fmt::format("/tmp/siloflow-study-{}-{}", ::getpid(), s));

    const auto r = read_report(out / "report.json");
    if (!r) {
      env.log.error("study: no report was written; see {}", an.log());
      return 1;
    }
    std::printf("\nstudy %s: %zu runs, %d failed%s\n", spec.name.c_str(), (*r)["runs"].size(), failed,
                interrupted ? " (interrupted)" : "");
    std::printf("  g lambda = %s m/s^2\n  k2       = %s\n", pm(*r, "g_lambda").c_str(), pm(*r, "k2", "{:.3f}").c_str());
    for (const auto& n : (*r)["notes"]) std::printf("  note: %s\n", n.get<std::string>().c_str());
    std::printf("  report: %s, plots: %s/*.png, recording: %s\n", (out / "report.json").c_str(), out.c_str(),
                (out / "recording.h5").c_str());
    return failed == nruns ? 1 : (interrupted ? 130 : 0);
  };
}

}  // namespace siloflow::app
