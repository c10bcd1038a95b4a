#include "siloflow/analyzer/service.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/logger.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <zmq.hpp>

#include "siloflow/analyzer/report.hpp"
#include "siloflow/proto/field_update.hpp"
#include "siloflow/proto/zmq_io.hpp"

namespace siloflow::analyzer {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::string pm(const Estimate& e, const char* f = "{:.4g}") {
  if (!e.ok()) return "n/a";
  if (!e.has_err()) return fmt::format(fmt::runtime(f), e.value);
  return fmt::format(fmt::runtime(std::string(f) + " +- {:.2g}"), e.value, e.err);
}

void write_outputs(const StudyAnalysis& s, const AnalyzerSpec& spec, const std::string& source, spdlog::logger& log) {
  if (spec.out.empty()) return;
  try {
    write_report(spec.out, s, spec.analysis, {source, spec.code_version});
  } catch (const std::exception& e) { log.error("analyzer: {}", e.what()); }
}

}  // namespace

void validate(const AnalyzerSpec& s) {
  validate(s.analysis);
  if (!(s.update_seconds > 0))
    throw std::invalid_argument(fmt::format("analyze.update_seconds = {}: must be > 0", s.update_seconds));
  if (s.exit_after_runs < 0)
    throw std::invalid_argument(fmt::format("analyze.exit_after_runs = {}: must be >= 0", s.exit_after_runs));
  if (!(s.exit_when_idle >= 0 && std::isfinite(s.exit_when_idle)))  // nan: it never exited
    throw std::invalid_argument(fmt::format(
        "analyze.exit_when_idle (--exit-when-idle) = {}: must be a finite number >= 0 (0 = never)", s.exit_when_idle));
}

std::string summary_table(const StudyAnalysis& s) {
  std::string t = fmt::format("{:<24} {:>6} {:>13}  {:<22} {:<22} {:<16} {}\n", "run", "R/d", "snapshots",
                              "v_z(0,0) [m/s]", "W [kg/s]", "a_eff(0,0)/g", "converged");
  for (const auto& r : s.runs)
    t += fmt::format("{:<24} {:>6.1f} {:>13}  {:<22} {:<22} {:<16} {}\n", r.run_id.substr(0, 24), r.R / r.d,
                     fmt::format("{} ({})", r.snapshots, r.snapshots_used), pm(r.v0), pm(r.W, "{:.4e}"),
                     pm(r.a_eff00_over_g, "{:.3f}"),
                     r.converged ? "yes" : (r.ended ? "ended: " : "no: ") + r.convergence);
  t += fmt::format(
      "study: g lambda = {} m/s^2, k2 = {}, fit chi2/dof {}; collapse chi2/dof {} (its k2 = {}); lambda {} "
      "(slope) vs {} (fit)\n",
      pm(s.g_lambda, "{:.4g}"), pm(s.k2, "{:.3f}"),
      s.fit_dof > 0
          ? fmt::format(
                "{:.2f}{}", s.fit_chi2 / s.fit_dof,
                std::isfinite(s.fit_chi2_expected) ? fmt::format(" (right errors: {:.2f})", s.fit_chi2_expected) : "")
          : "n/a",
      s.collapse_chi2_per_dof.ok() ? fmt::format("{:.3f}", s.collapse_chi2_per_dof.value) : "n/a",
      pm(s.collapse_k2, "{:.3f}"), pm(s.lambda_from_slope, "{:.3f}"), pm(s.lambda, "{:.3f}"));
  if (!s.collapse_by_height.empty()) {
    std::string h;
    for (const auto& c : s.collapse_by_height)
      h += fmt::format("{}z <= {:g} R: {:.2f}", h.empty() ? "" : ", ", c.z_max_R, c.chi2_per_dof);
    t += "       collapse chi2/dof by height (where the scaling form holds): " + h + "\n";
  }
  t += fmt::format("       Beverloo C = {}, k = {}; C1 = {}; nu = {}; {}\n", pm(s.beverloo_C, "{:.4g}"),
                   pm(s.beverloo_k, "{:.3f}"), pm(s.C1, "{:.4g}"), pm(s.nu, "{:.3f}"),
                   s.converged ? "converged" : "not converged: " + s.convergence);
  return t;
}

bool make_plots(const std::string& dir, const AnalyzerSpec& spec, spdlog::logger& log) {
  namespace fs = std::filesystem;
  std::string script;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  const std::vector<fs::path> candidates{exe.parent_path() / "share/siloflow/siloflow_plots.py",
                                         fs::path(SILOFLOW_PLOT_SCRIPT_SOURCE)};
  for (const auto& c : candidates)
    if (fs::exists(c)) {
      script = c.string();
      break;
    }
  if (script.empty()) {
    log.warn("analyzer: no plots: siloflow_plots.py not found (looked in {} and {})", candidates[0].string(),
             candidates[1].string());
    return false;
  }
  std::string py = spec.python;
  if (py.empty()) py = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  auto quote = [](const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  };
  const std::string cmd = quote(py) + " " + quote(script) + " " + quote(dir) + " --formats png,svg 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) {
    log.warn("analyzer: no plots: cannot run {}", py);
    return false;
  }
  char line[1024];
  std::string last;
  int files = 0;
  while (std::fgets(line, sizeof line, p)) {
    last = line;
    if (!last.empty() && last.back() == '\n') last.pop_back();
    if (last.rfind("wrote ", 0) == 0)
      ++files;
    else
      log.debug("plots: {}", last);
  }
  const int st = ::pclose(p);
  if (st != 0) {
    log.warn("analyzer: plotting failed: {}", last);
    return false;
  }
  log.info("analyzer: {} plot files in {}", files, dir);
  return true;
}

StudyAnalysis run_from_recordings(const std::vector<std::string>& paths, const OpenRecording& open,
                                  const AnalyzerSpec& spec, spdlog::logger& log, const std::atomic<bool>& stop) {
  validate(spec);
  if (paths.empty()) throw std::invalid_argument("analyze --from: no recording given");
  // every run of every recording, in the order given; a run id found in several is taken
  // from the last (a radius run again later replaces the first try), and the log says so
  std::vector<std::unique_ptr<RecordedRuns>> recs;
  std::vector<std::pair<std::size_t, std::string>> all;  // (recording, run id)
  std::vector<std::string> all_ids;
  for (const auto& path : paths) {
    recs.push_back(open(path));
    for (const auto& id : recs.back()->run_ids()) {
      const auto seen = std::find(all_ids.begin(), all_ids.end(), id);
      if (seen != all_ids.end()) {
        const auto at = static_cast<std::size_t>(seen - all_ids.begin());
        log.warn("analyzer: run {} is in {} and in {}: taken from {}", id, paths[all[at].first], path, path);
        all[at].first = recs.size() - 1;
        continue;
      }
      all.emplace_back(recs.size() - 1, id);
      all_ids.push_back(id);
    }
  }
  for (const auto& want : spec.runs)
    if (std::find(all_ids.begin(), all_ids.end(), want) == all_ids.end())
      throw std::invalid_argument(fmt::format("analyze.runs: {} is not in {} (its runs: {})", want,
                                              fmt::join(paths, ", "), fmt::join(all_ids, ", ")));
  std::vector<RunAnalysis> runs;
  for (const auto& [k, id] : all) {
    if (stop) break;
    if (!spec.runs.empty() && std::find(spec.runs.begin(), spec.runs.end(), id) == spec.runs.end()) continue;
    if (spec.stored_fields) {
      auto u = recs[k]->stored_fields(id);
      if (!u) {
        log.warn("analyzer: run {} has no recorded fields; it is left out (drop --stored-fields to rebuild them)", id);
        continue;
      }
      runs.push_back(analyze_run(*u, spec.analysis));
    } else {
      runs.push_back(analyze_run(recs[k]->rebuilt_fields(id, stop), spec.analysis));
    }
  }
  auto s = analyze_study(std::move(runs), spec.analysis);
  write_outputs(s, spec, fmt::format("{}", fmt::join(paths, ", ")), log);
  if (!spec.out.empty() && spec.plots) make_plots(spec.out, spec, log);
  return s;
}

StudyAnalysis run_live(zmq::context_t& ctx, const AnalyzerSpec& spec, spdlog::logger& log,
                       const std::atomic<bool>& stop) {
  validate(spec);
  const std::string server = proto::resolve_public_key(spec.server_key);
  std::optional<proto::CurveKeys> client;
  if (!spec.client_key.empty()) client = proto::read_curve_keys(spec.client_key);
  zmq::socket_t sub(ctx, zmq::socket_type::sub), req(ctx, zmq::socket_type::dealer);
  sub.set(zmq::sockopt::linger, 0);
  req.set(zmq::sockopt::linger, 0);
  sub.set(zmq::sockopt::subscribe, "");
  proto::connect_endpoint(sub, spec.fields, server, client ? &*client : nullptr);
  proto::connect_endpoint(req, spec.requests, server, client ? &*client : nullptr);
  log.info("analyzer: listening for fields at {} (requests to {}){}", spec.fields, spec.requests,
           spec.stop_converged ? "; converged runs are told to stop" : "");
  // The stop control carries the collector's control key (docs/protocol.md), read when a
  // stop is sent: the collector may have (re)started, and written a new key, since.
  if (spec.stop_converged && spec.control_key.empty())
    log.warn(
        "analyzer: --stop-converged without --control-key: the collector refuses stops that do not carry its key "
        "(give --control-key RECORDING.control-key)");
  else if (spec.stop_converged && !std::ifstream(spec.control_key))
    log.warn(
        "analyzer: --control-key {}: cannot read it now; until the collector has written it there, the stops "
        "go without the key and the collector refuses them",
        spec.control_key);
  auto stop_body = [&] {
    nlohmann::json j = {{"command", "stop"}, {"reason", "converged"}};
    std::ifstream in(spec.control_key);
    std::string key;
    if (!spec.control_key.empty() && !(in >> key))
      log.warn("analyzer: --control-key {}: no key there (yet); the stop goes without it", spec.control_key);
    if (!key.empty()) j["key"] = key;
    return j.dump();
  };

  struct Entry {
    proto::FieldUpdate u;
    std::optional<RunAnalysis> a;
    bool dirty = true;
    bool stop_sent = false;
  };
  std::map<std::string, Entry> runs;
  auto request = [&] { proto::send(req, proto::body_message(proto::Kind::field_request, "", ""), true); };
  request();
  auto last_update = Clock::now(), last_request = Clock::now(), last_analysis = Clock::now() - std::chrono::hours(1);
  bool any_dirty = false;
  StudyAnalysis study = analyze_study({}, spec.analysis);
  std::int64_t bad = 0;
  const std::string source = "live: " + spec.fields;

  bool heard = false;  // any message from the collector yet
  const auto started = Clock::now();
  auto take = [&](zmq::socket_t& s) {
    proto::Received msg;
    while (proto::receive(s, msg, false, true)) {
      if (!msg.ok()) {
        if (bad++ < 5) log.warn("analyzer: bad message dropped: {}", msg.decoded.error);
        continue;
      }
      const auto& m = msg.message();
      heard = true;
      if (m.kind != proto::Kind::field_update) continue;  // field_request_end and others
      try {
        auto u = proto::parse_field_update(m);
        const auto [it, fresh] = runs.try_emplace(u.fields.run_id);
        Entry& e = it->second;
        // keep the latest: more snapshots, or as many and (now) ended; a late
        // request's answer may be older than what the publisher already sent
        const auto have = e.u.fields.snapshots_total, got = u.fields.snapshots_total;
        if (fresh || got > have || (got == have && (u.run_ended || !e.u.run_ended))) {
          e.u = std::move(u);
          e.dirty = any_dirty = true;
        }
        last_update = Clock::now();
      } catch (const std::exception& ex) {
        if (bad++ < 5) log.warn("analyzer: bad field update dropped: {}", ex.what());
      }
    }
  };

  auto analyse = [&] {
    std::vector<RunAnalysis> all;
    for (auto& [id, e] : runs) {
      if (e.dirty || !e.a) e.a = analyze_run(e.u, spec.analysis), e.dirty = false;
      all.push_back(*e.a);
    }
    study = analyze_study(std::move(all), spec.analysis);
    any_dirty = false;
    last_analysis = Clock::now();
    std::fputs(summary_table(study).c_str(), stdout);
    std::fflush(stdout);
    write_outputs(study, spec, source, log);
    if (spec.stop_converged)
      for (auto& [id, e] : runs)
        if (e.a && e.a->converged && !e.u.run_ended && !e.stop_sent) {
          const std::string body = stop_body();
          proto::send(req, proto::body_message(proto::Kind::control, id, body), true);
          e.stop_sent = true;
          log.info("analyzer: run {} has converged; told its sim to stop", id);
        }
  };

  while (!stop) {
    zmq::pollitem_t items[] = {{sub.handle(), 0, ZMQ_POLLIN, 0}, {req.handle(), 0, ZMQ_POLLIN, 0}};
    proto::poll(items, 2, std::chrono::milliseconds(200));
    take(sub);
    take(req);
    if (any_dirty && since(last_analysis) >= spec.update_seconds) analyse();
    std::int64_t ended = 0;
    for (const auto& [id, e] : runs) ended += e.u.run_ended;
    if (spec.exit_after_runs > 0 && ended >= spec.exit_after_runs && !any_dirty) {
      log.info("analyzer: {} runs have ended", ended);
      break;
    }
    if (spec.exit_when_idle > 0 && since(last_update) > spec.exit_when_idle) {
      log.info("analyzer: no field update for {:.0f} s", spec.exit_when_idle);
      break;
    }
    if (!heard && since(started) > 30) {
      log.warn(
          "analyzer: no answer from a collector at {} in 30 s: is it running there? (a collector that binds "
          "with CURVE keys needs --server-key, on this machine too); still trying",
          spec.requests);
      heard = true;  // said once
    }
    // a collector that started later, or restarted: ask again while nothing comes
    if (since(last_update) > 10 && since(last_request) > 10) {
      request();
      last_request = Clock::now();
    }
  }
  if (any_dirty || runs.empty()) analyse();
  if (!spec.out.empty() && spec.plots) make_plots(spec.out, spec, log);
  return study;
}

}  // namespace siloflow::analyzer
