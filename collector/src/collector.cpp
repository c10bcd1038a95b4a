#include "siloflow/collector/collector.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <spdlog/logger.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <zmq.hpp>

#include "siloflow/collector/accumulator.hpp"
#include "siloflow/collector/recording.hpp"
#include "siloflow/proto/field_update.hpp"
#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/zmq_io.hpp"

namespace siloflow::collector {
namespace {

using Clock = std::chrono::steady_clock;

// The n-th occurrence of a warned-about event is logged: the first 10, then every 1000th.
bool worth_logging(std::int64_t n) { return n <= 10 || n % 1000 == 0; }
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

struct RunState {
  RunState(proto::RunInfo i, const BinningSpec& b) : info(std::move(i)), acc(b, info) {}
  proto::RunInfo info;
  RunAccumulator acc;
  std::uint64_t last_seq = 0;                                   // last recorded sequence number
  double last_time = -std::numeric_limits<double>::infinity();  // time of the last recorded snapshot
  bool started = false;                                         // run_start recorded (seq 0)
  bool end_is_last = false;  // the last recorded message is the run_end (superseded if the run goes on)
  bool ended = false;
  std::int64_t since_update = 0;
  std::optional<zmq::message_t> sim;  // routing id of the sim that feeds it (acks, controls): its owner
  std::string token;                  // its run_start's token (empty: not known since a restart, or none sent)
  std::string token_digest;           // a resumed run's: the recorded digest of its token ("" in old recordings)
  std::string end_reason;
  bool resend = false;                          // a message arrived out of order in this batch
  std::uint64_t asked_for = 0;                  // the message that made us ask for a resend
  Clock::time_point last_heard = Clock::now();  // last message (heartbeats included) from its sim
};

class Service {
 public:
  Service(zmq::context_t& ctx, const CollectorSpec& spec, spdlog::logger& log)
      : spec_(spec),
        log_(log),
        ingest_(ctx, zmq::socket_type::router),
        pub_(ctx, zmq::socket_type::pub),
        req_(ctx, zmq::socket_type::router) {
    std::optional<proto::CurveKeys> keys;
    if (!spec.curve_key.empty()) {
      keys = proto::read_curve_keys(spec.curve_key);
      if (keys->secret_key.empty())
        throw std::invalid_argument("--curve-key " + spec.curve_key + ": holds no secret key (use the .key file)");
    }
    if (!spec.curve_clients.empty()) {
      if (!keys) throw std::invalid_argument("--curve-clients needs --curve-key (the server's key pair)");
      allow_ = std::make_unique<proto::CurveAllowList>(ctx, proto::read_allowed_clients(spec.curve_clients));
      // (CURVE connections always go through the handler; plain local ones do not, having no ZAP domain)
    }
    for (auto* s : {&pub_, &req_}) s->set(zmq::sockopt::linger, 0);
    ingest_.set(zmq::sockopt::linger, 2000);  // the last acks still go out when the collector exits
    ingest_.set(zmq::sockopt::router_mandatory, 0);
    pub_.set(zmq::sockopt::sndhwm, 100);
    open_control_key();  // first: a refused --control-key made the recording (empty) before it was refused
    if (!spec.recording.empty()) resume(spec.recording);
    const auto in = proto::bind_endpoint(ingest_, spec.listen, keys ? &*keys : nullptr, "--listen");
    const auto fi = proto::bind_endpoint(pub_, spec.fields, keys ? &*keys : nullptr, "--fields");
    const auto rq = proto::bind_endpoint(req_, spec.requests, keys ? &*keys : nullptr, "--requests");
    log_.info("collector: snapshots on {}, fields on {}, requests on {}{}; {}", in, fi, rq,
              spec.recording.empty() ? ", not recording" : ", recording to " + spec.recording,
              control_path_.empty() ? "controls refused (no --control-key file)"
                                    : "controls need the key in " + control_path_);
  }

  CollectorStats run(const std::atomic<bool>& stop) {
    auto last_msg = Clock::now(), last_status = Clock::now();
    while (!stop.load()) {
      zmq::pollitem_t items[] = {{ingest_.handle(), 0, ZMQ_POLLIN, 0},
                                 {req_.handle(), 0, ZMQ_POLLIN, 0},
                                 {allow_ ? allow_->socket().handle() : nullptr, 0, ZMQ_POLLIN, 0}};
      proto::poll(items, allow_ ? 3 : 2, std::chrono::milliseconds(200));
      if (allow_ && (items[2].revents & ZMQ_POLLIN)) {
        if (const int refused = allow_->serve())
          log_.warn("collector: refused {} connection(s) from clients whose CURVE key is not in {}", refused,
                    spec_.curve_clients);
      }
      if (items[0].revents & ZMQ_POLLIN) {
        ingest_batch();
        last_msg = Clock::now();
      }
      if (items[1].revents & ZMQ_POLLIN) serve_requests();
      if (spec_.status_seconds > 0 && since(last_status) > spec_.status_seconds) {
        status();
        last_status = Clock::now();
      }
      if (spec_.exit_after_runs > 0 && stats_.runs_ended >= spec_.exit_after_runs) {
        log_.info("collector: {} runs ended; exiting", stats_.runs_ended);
        break;
      }
      if (spec_.exit_when_idle > 0 && since(last_msg) > spec_.exit_when_idle) {
        log_.info("collector: no message for {:g} s; exiting", spec_.exit_when_idle);
        break;
      }
    }
    if (recorder_) {
      for (auto& [id, r] : runs_) recorder_->write_fields(r.acc.fields());
      recorder_->flush();
    }
    status();
    return stats_;
  }

 private:
  // Rebuilds the accumulators from a recording left by an earlier collector.
  void resume(const std::string& path) {
    if (std::filesystem::exists(path)) {
      RecordingReader reader(path);
      for (const auto& rec : reader.runs()) {
        const std::string& id = rec.run_id;
        RunState r(rec.info, spec_.binning);
        r.token_digest = std::move(r.info.token_digest);  // kept to check its announcer, not published
        r.info.token_digest.clear();
        r.started = true;
        for (std::uint64_t i = 0; i < rec.snapshots; ++i) {
          const proto::Snapshot s = reader.snapshot(id, i);
          r.acc.add(s.seq, s.header, proto::arrays_of(s));
          r.last_time = std::max(r.last_time, s.header.time);
        }
        r.last_seq = rec.last_seq;
        // an interrupted run is resumable: it counts as going on until its sim says otherwise
        std::string note;
        if (rec.ended) {
          if (auto e = reader.run_end(id)) r.end_reason = e->reason;
          r.ended = r.end_reason != "interrupted";
          r.end_is_last = true;
          note = r.ended ? " (ended)" : " (interrupted: waiting for its sim to continue it)";
        }
        log_.info("collector: resumed run {} from {}: {} snapshots, last sequence number {}{}", id, path, rec.snapshots,
                  r.last_seq, note);
        stats_.runs++;
        runs_.emplace(id, std::move(r));
      }
    }
    RecordingOptions ro;
    ro.compression = spec_.compression;
    ro.chunk = 0;  // a chunk per snapshot
    recorder_ = std::make_unique<Recorder>(path, ro);
  }

  // A fresh control key in a file only this user can read (written before the sockets bind).
  void open_control_key() {
    control_path_ = spec_.control_key_file;
    if (control_path_.empty() && !spec_.recording.empty()) control_path_ = spec_.recording + ".control-key";
    if (control_path_.empty()) return;
    control_key_ = proto::make_run_token();
    try {
      proto::write_secret_file(control_path_, control_key_ + "\n");
    } catch (const std::runtime_error& e) {
      throw std::runtime_error("--control-key " + control_path_ + ": " + e.what() + ": the control key goes there");
    }
  }

  // A control passed on to the run's sim only with this collector's key (which it strips).
  void control(const proto::Received& msg) {
    const proto::MessageView& m = msg.message();
    auto it = runs_.find(m.run_id);
    if (it == runs_.end() || !it->second.sim) {
      log_.warn("collector: control for unknown run {} dropped", m.run_id);
      return;
    }
    nlohmann::json body = nlohmann::json::parse(m.body, nullptr, false);
    const bool keyed = !control_key_.empty() && body.is_object() && body.contains("key") && body["key"].is_string() &&
                       body["key"].get<std::string>() == control_key_;
    if (!keyed) {
      ++stats_.controls_refused;
      if (worth_logging(stats_.controls_refused))
        log_.warn("collector: control for run {} refused ({} so far): it does not carry this collector's control key{}",
                  m.run_id, stats_.controls_refused,
                  control_path_.empty() ? " (none: give collect --control-key FILE)"
                                        : " (give the analyzer --control-key " + control_path_ + ")");
      return;
    }
    body.erase("key");
    const std::string forwarded = body.dump();
    log_.info("collector: control for run {}: {}", m.run_id, forwarded);
    proto::MessageView out = m;
    out.body = forwarded;
    proto::send_to(ingest_, *it->second.sim, out);
  }

  void bad(const std::string& why) {
    ++stats_.bad_messages;
    if (worth_logging(stats_.bad_messages))
      log_.warn("collector: dropped a bad message ({} so far): {}", stats_.bad_messages, why);
  }

  void ingest_batch() {
    std::map<std::string, RunState*> touched;
    unknown_this_batch_.clear();
    proto::Received msg;
    for (int k = 0; k < spec_.batch && proto::receive(ingest_, msg, true, true); ++k) {
      ++stats_.messages;
      if (!msg.ok()) {
        bad(msg.decoded.error);
        continue;
      }
      try {
        if (RunState* r = handle(msg)) touched[msg.message().run_id] = r;
      } catch (const std::invalid_argument& e) {
        const proto::MessageView& m = msg.message();
        bad(std::string(proto::kind_name(m.kind)) + " of run " + m.run_id + ": " + e.what());
        // its sender stops and says "refused" rather than waiting for an answer that never comes
        if (m.kind == proto::Kind::run_start && proto::valid_run_id(m.run_id)) refused_ack(msg);
      }
    }
    if (touched.empty()) return;
    if (recorder_) recorder_->flush();  // durable before it is acknowledged
    for (auto& [id, r] : touched) {
      ack(*r, id, r->resend ? proto::kAckResend : proto::kAckOk);
      r->resend = false;
      if (r->since_update >= spec_.binning.field_every || r->ended) publish(*r);
    }
  }

  void ack(RunState& r, const std::string& id, std::uint32_t status) {
    if (!r.sim) return;
    const std::string body = proto::ack_body({r.last_seq, status, 0});
    proto::send_to(ingest_, *r.sim, proto::body_message(proto::Kind::ack, id, body));
  }

  void unknown_run(const proto::Received& msg) {
    const std::string body = proto::ack_body({0, proto::kAckUnknownRun, 0});
    proto::send_to(ingest_, *msg.routing_id, proto::body_message(proto::Kind::ack, msg.message().run_id, body));
  }

  static bool owns(const RunState& r, const zmq::message_t& peer) {
    return r.sim && r.sim->size() == peer.size() && std::memcmp(r.sim->data(), peer.data(), peer.size()) == 0;
  }

  // Tells the sender of `msg` that its run is refused (it stops streaming it).
  void refused_ack(const proto::Received& msg) {
    const std::string body = proto::ack_body({0, proto::kAckRefused, 0});
    proto::send_to(ingest_, *msg.routing_id, proto::body_message(proto::Kind::ack, msg.message().run_id, body));
  }

  // A run_start for a run that another sim owns, or beyond --max-runs: refused, and that sim told.
  void refuse(const proto::Received& msg, const std::string& why) {
    ++stats_.refused;
    if (worth_logging(stats_.refused))
      log_.warn("collector: refused run_start of run {} ({} so far): {}", msg.message().run_id, stats_.refused, why);
    refused_ack(msg);
  }

  // Returns the run whose state changed (to be acknowledged), or nullptr.
  // Long (~95 lines) on purpose: the ingest protocol as one switch over the message kinds
  // (docs/protocol.md), each case a few lines that share the run lookup and the sequence check.
  RunState* handle(const proto::Received& msg) {
    const proto::MessageView& m = msg.message();
    if (!proto::valid_run_id(m.run_id))
      throw std::invalid_argument("run id of " + std::to_string(m.run_id.size()) +
                                  " bytes: must be 1 to 128 printable characters without spaces");
    auto it = runs_.find(m.run_id);
    // Only the sim that announced a run (its run_start, with the run's token) feeds it: a
    // message for the run from any other client is not recorded, and that client is asked
    // to announce the run first (a genuine sim that reconnected or restarted does so with
    // the run's token; anyone else is then refused).
    if (it != runs_.end() && m.kind != proto::Kind::run_start && !owns(it->second, *msg.routing_id)) {
      ++stats_.foreign;
      if (unknown_this_batch_.insert(m.run_id).second) unknown_run(msg);
      return nullptr;
    }
    if (it != runs_.end() && m.kind != proto::Kind::run_start) it->second.last_heard = Clock::now();
    switch (m.kind) {
      case proto::Kind::run_start: {
        proto::RunInfo info = proto::parse_run_info(m.body);
        proto::check_run_geometry(info);
        if (info.run_id != m.run_id) throw std::invalid_argument("run_start names run " + info.run_id);
        const std::string token = std::move(info.token);
        info.token.clear();         // never recorded nor published
        info.token_digest.clear();  // the collector's own to record
        if (it != runs_.end() && !it->second.token.empty() && token != it->second.token) {
          refuse(msg, "another sim streams this run (its run_start carried another token)");
          return nullptr;
        }
        if (it != runs_.end() && it->second.token.empty() && !it->second.token_digest.empty() &&
            proto::token_digest(token) != it->second.token_digest) {
          // a resumed run: only the sim or import that started it (its checkpoint's or token file's token)
          refuse(msg, "the recording holds this run from another sim or import (its token's digest differs)");
          return nullptr;
        }
        if (it == runs_.end() && static_cast<std::int64_t>(runs_.size()) >= spec_.max_runs) {
          refuse(msg, "this collector holds " + std::to_string(runs_.size()) + " runs, its --max-runs (give a " +
                          "larger --max-runs, or another recording)");
          return nullptr;
        }
        if (it == runs_.end()) {
          it = runs_.emplace(m.run_id, RunState(info, spec_.binning)).first;
          ++stats_.runs;
          log_.info("collector: run {} started ({}D, R = {:g} d, H = {:g} d, a snapshot every {:.4g} s)", m.run_id,
                    info.dim, info.aperture_radius / info.d, info.silo_radius / info.d, info.snapshot_interval);
        } else {
          RunState& r = it->second;
          if (r.end_is_last) {
            // continued from its final checkpoint: its next snapshot takes the run_end's number
            r.last_seq -= 1;
            r.end_is_last = false;
          }
          log_.info("collector: run {} announced again (a restarted sim); continuing after sequence number {}",
                    m.run_id, r.last_seq);
          r.ended = false;  // it goes on
        }
        RunState& r = it->second;
        if (!r.started && recorder_) {
          proto::RunInfo kept = info;
          kept.token_digest = proto::token_digest(token);        // so that a later collector knows the run's owner
          const std::string clean = proto::run_info_json(kept);  // the body without the token
          proto::MessageView recorded = m;
          recorded.body = clean;
          recorder_->write(recorded);
        }
        r.started = true;
        if (r.token.empty()) r.token = token;  // a run resumed from the recording: its first announcer's
        r.sim.emplace(msg.routing_id->data(), msg.routing_id->size());
        r.last_heard = Clock::now();
        return &r;
      }
      case proto::Kind::heartbeat: return nullptr;
      case proto::Kind::snapshot:
      case proto::Kind::run_end: {
        if (it == runs_.end()) {
          if (unknown_this_batch_.insert(m.run_id).second) unknown_run(msg);
          return nullptr;
        }
        RunState& r = it->second;
        if (m.seq <= r.last_seq) {
          ++stats_.duplicates;
          return &r;  // acknowledged again: it is on disk already
        }
        if (m.seq > r.last_seq + 1) {
          // a message is missing before this one: if the sim still holds it (it was lost on the way to a
          // collector that died), ask for everything after the last recorded; if not (a new collector, a
          // sim restarted from a checkpoint), record on and count the gap
          std::int64_t retained = 0;
          if (m.kind == proto::Kind::snapshot) retained = proto::parse_snapshot_body(m.body).retained_from;
          // (a message sent again without the missing ones before it says the same, e.g. a run_end)
          const bool resendable =
              (retained <= 0 || static_cast<std::uint64_t>(retained) <= r.last_seq + 1) && r.asked_for != m.seq;
          if (resendable) {
            r.asked_for = m.seq;
            ++stats_.out_of_order;
            if (worth_logging(stats_.out_of_order))
              log_.warn("collector: run {}: sequence number {} came after {}; asking the sim to send again from {}",
                        m.run_id, m.seq, r.last_seq, r.last_seq + 1);
            r.resend = true;
            return &r;
          }
          const std::uint64_t missing = m.seq - r.last_seq - 1;
          stats_.gaps += static_cast<std::int64_t>(missing);
          log_.warn(
              "collector: run {}: sequence numbers {} to {} are not in this recording and the sim no longer "
              "has them (a new collector or recording, or a sim restarted from a checkpoint)",
              m.run_id, r.last_seq + 1, m.seq - 1);
        }
        if (m.kind == proto::Kind::snapshot) {
          if (r.ended)  // a continuation announces the run again (run_start) before its next snapshot
            throw std::invalid_argument(fmt::format(
                "snapshot {} of run {}: after the run's run_end (a sim continuing it announces it again first)", m.seq,
                m.run_id));
          const proto::SnapshotRef s = proto::view_snapshot(m);  // throws for inconsistent arrays: nothing recorded
          if (s.header.time < r.last_time)                       // a run's time does not go back: nothing recorded
            throw std::invalid_argument(fmt::format(
                "snapshot {} of run {} at t = {:.9g} s: before the run's last recorded snapshot (t = {:.9g} s)", m.seq,
                m.run_id, s.header.time, r.last_time));
          if (recorder_) recorder_->write(m);
          r.last_time = s.header.time;
          r.acc.add(m.seq, s.header, s.arrays);
          r.end_is_last = false;
          ++r.since_update;
          ++stats_.snapshots;
          stats_.grains_binned += static_cast<std::int64_t>(s.header.count);
        } else {
          const proto::RunEnd e = proto::parse_run_end(m.body);
          if (recorder_) recorder_->write(m);
          r.ended = true;
          r.end_is_last = true;
          r.end_reason = e.reason;
          ++stats_.runs_ended;
          const proto::Fields f = r.acc.fields();
          log_.info("collector: run {} ended ({}): {} snapshots, {} used, W = {:.5g} +- {:.2g} kg/s", m.run_id,
                    e.reason, f.snapshots_total, f.snapshots_used, f.W, f.W_err);
        }
        r.last_seq = m.seq;
        return &r;
      }
      default:
        throw std::invalid_argument("a " + std::string(proto::kind_name(m.kind)) + " message on the ingest socket");
    }
  }

  proto::FieldUpdate update_of(const RunState& r) const { return {r.info, r.acc.fields(), r.ended}; }

  void publish(RunState& r) {
    const proto::FieldUpdate u = update_of(r);
    if (recorder_) recorder_->write_fields(u.fields);
    std::string body;
    proto::send(pub_, proto::field_update_message(u, body), true);
    r.since_update = 0;
    ++stats_.field_updates;
  }

  void serve_requests() {
    proto::Received msg;
    while (proto::receive(req_, msg, true, true)) {
      if (!msg.ok()) {
        bad("request: " + msg.decoded.error);
        continue;
      }
      const proto::MessageView& m = msg.message();
      ++stats_.requests;
      if (m.kind == proto::Kind::field_request) {
        // every run (or the one named), then the end marker
        for (const auto& [id, r] : runs_) {
          if (!m.run_id.empty() && m.run_id != id) continue;
          const proto::FieldUpdate u = update_of(r);
          std::string body;
          proto::send_to(req_, *msg.routing_id, proto::field_update_message(u, body));
        }
        proto::send_to(req_, *msg.routing_id, proto::body_message(proto::Kind::field_request_end, "", ""));
      } else if (m.kind == proto::Kind::control) {
        control(msg);
      } else {
        bad("a " + std::string(proto::kind_name(m.kind)) + " message on the request socket");
      }
    }
  }

  void status() {
    if (runs_.empty()) return;
    for (const auto& [id, r] : runs_) {
      const proto::Fields f = r.acc.fields();
      const double silent = since(r.last_heard);
      log_.info("collector: {} {}: {} snapshots ({} used), W = {:.5g} +- {:.2g} kg/s{}", id,
                r.ended ? "ended" : "running", f.snapshots_total, f.snapshots_used, f.W, f.W_err,
                !r.ended && silent > 60 ? fmt::format(" -- its sim has been silent for {:.0f} s", silent) : "");
    }
    if (stats_.bad_messages || stats_.out_of_order || stats_.gaps)
      log_.warn("collector: {} bad messages dropped, {} out of order (sent again), {} sequence numbers missing",
                stats_.bad_messages, stats_.out_of_order, stats_.gaps);
    if (stats_.refused || stats_.foreign)
      log_.warn(
          "collector: {} run_starts refused (a run of another sim, or beyond --max-runs), {} messages from clients "
          "that had not "
          "announced their run (not recorded)",
          stats_.refused, stats_.foreign);
  }

  CollectorSpec spec_;
  spdlog::logger& log_;
  zmq::socket_t ingest_, pub_, req_;
  std::unique_ptr<proto::CurveAllowList> allow_;  // admits listed CURVE clients (--curve-clients)
  std::unique_ptr<Recorder> recorder_;
  std::map<std::string, RunState> runs_;
  std::set<std::string> unknown_this_batch_;
  CollectorStats stats_;
  std::string control_path_, control_key_;  // the control key's file and the key (empty: controls refused)
};

}  // namespace

void validate(const CollectorSpec& s) {
  validate(s.binning);
  if (s.listen.empty()) throw std::invalid_argument("--listen: must name an endpoint");
  if (s.fields.empty()) throw std::invalid_argument("--fields: must name an endpoint");
  if (s.requests.empty()) throw std::invalid_argument("--requests: must name an endpoint");
  if (s.compression < 0 || s.compression > 9)
    throw std::invalid_argument("collect.compression = " + std::to_string(s.compression) + ": must be in [0, 9]");
  if (s.batch < 1) throw std::invalid_argument("collect.batch = " + std::to_string(s.batch) + ": must be >= 1");
  if (s.exit_after_runs < 0) throw std::invalid_argument("--exit-after-runs: must be >= 0");
  if (s.max_runs < 1)
    throw std::invalid_argument("--max-runs = " + std::to_string(s.max_runs) + ": must be >= 1 (default 256)");
  if (!(s.exit_when_idle >= 0 && std::isfinite(s.exit_when_idle)))
    throw std::invalid_argument("--exit-when-idle: must be a finite number >= 0 (0 = never)");
  if (!s.recording.empty()) {
    const std::string ext = std::filesystem::path(s.recording).extension().string();
    if (ext != ".h5" && ext != ".hdf5")
      throw std::invalid_argument("--record " + s.recording + ": the extension must be .h5 or .hdf5 (it is HDF5)");
  }
  // the endpoints' form (a tcp port beyond 65535, a bad private:// name) before the
  // recording or the control key is made
  for (const auto& [option, e] :
       {std::pair{"--listen", &s.listen}, {"--fields", &s.fields}, {"--requests", &s.requests}}) {
    try {
      (void)proto::resolve_endpoint(*e, false);
    } catch (const std::invalid_argument& x) { throw std::invalid_argument(std::string(option) + ": " + x.what()); }
  }
}

CollectorStats run_collector(zmq::context_t& ctx, const CollectorSpec& spec, spdlog::logger& log,
                             const std::atomic<bool>& stop) {
  validate(spec);
  Service s(ctx, spec, log);
  return s.run(stop);
}

}  // namespace siloflow::collector
