#include "siloflow/proto/stream_sink.hpp"

#include <spdlog/logger.h>

#include <cstddef>
#include <cstring>
#include <optional>
#include <stdexcept>

#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/zmq_io.hpp"

namespace siloflow::proto {
namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
}  // namespace

StreamSink::StreamSink(zmq::context_t& ctx, StreamOptions opt, spdlog::logger& log)
    : sock_(ctx, zmq::socket_type::dealer),
      opt_(std::move(opt)),
      log_(log),
      last_ack_(Clock::now()),
      last_progress_(Clock::now()) {
  if (opt_.window < 1) throw std::invalid_argument("stream.window: must be >= 1");
  sock_.set(zmq::sockopt::linger, 0);
  sock_.set(zmq::sockopt::immediate, 1);  // queue only to a connected collector: nothing piles up while it is away
  sock_.set(zmq::sockopt::sndhwm, 2 * opt_.window + 4);
  std::optional<CurveKeys> mine;
  if (!opt_.client_key_file.empty()) mine = read_curve_keys(opt_.client_key_file);
  connect_endpoint(sock_, opt_.endpoint, opt_.server_public_key, mine ? &*mine : nullptr);
}

StreamSink::~StreamSink() = default;

void StreamSink::send_pending(Pending& p) {
  MessageView m;
  m.kind = p.kind;
  m.run_id = p.run_id;
  m.seq = p.seq;
  std::string body = p.body;
  if (p.kind == Kind::snapshot && body.size() == sizeof(SnapshotHeader)) {
    // the lowest number of this run still kept (resendable), as of now
    std::uint64_t low = p.seq;
    for (const auto& q : pending_)
      if (q.run_id == p.run_id && q.kind != Kind::run_start) low = std::min(low, q.seq);
    const auto retained = static_cast<std::int64_t>(low);
    std::memcpy(body.data() + offsetof(SnapshotHeader, retained_from), &retained, sizeof retained);
  }
  m.body = body;
  m.arrays = p.meta;
  for (std::size_t i = 0; i < p.arrays.size(); ++i) m.arrays[i].data = p.arrays[i].data();
  if (send(sock_, m, true)) {  // never blocks: a full or unconnected socket leaves it for later
    if (p.sent) ++resent_;
    p.sent = true;
    p.sent_at = Clock::now();
  }
}

void StreamSink::service() {
  const bool overdue = seconds_since(last_ack_) > opt_.ack_timeout;
  for (auto& p : pending_)
    if (!p.sent || (overdue && seconds_since(p.sent_at) > opt_.ack_timeout)) send_pending(p);
}

bool StreamSink::repeated(std::map<std::string, std::pair<std::uint64_t, Clock::time_point>>& marks,
                          const std::string& run, std::uint64_t seq) {
  auto& last = marks[run];
  if (last.first == seq && last.second != Clock::time_point{} && seconds_since(last.second) < opt_.ack_timeout)
    return true;
  last = {seq, Clock::now()};
  return false;
}

void StreamSink::pump(std::chrono::milliseconds wait) {
  zmq::pollitem_t item{sock_.handle(), 0, ZMQ_POLLIN, 0};
  if (proto::poll(&item, 1, wait) <= 0) return;
  Received r;
  while (receive(sock_, r, false, true)) {
    if (!r.ok()) {
      log_.warn("stream: a malformed reply from the collector was ignored: {}", r.decoded.error);
      continue;
    }
    const MessageView& m = r.message();
    if (m.kind == Kind::control) {
      controls_.emplace_back(m.body);
      continue;
    }
    if (m.kind != Kind::ack) continue;
    Ack a;
    try {
      a = parse_ack_body(m.body);
    } catch (const std::exception& e) {
      log_.warn("stream: bad ack ignored: {}", e.what());
      continue;
    }
    if (a.status == kAckRefused) {
      give_up("the collector at " + opt_.endpoint + " refused run " + m.run_id +
              ": another sim or import owns a run of that id (" + opt_.refused_hint +
              "), or the collector found the run_start not acceptable or holds its --max-runs (its log says which)");
      return;
    }
    acknowledged_once_ = true;
    last_ack_ = Clock::now();
    if (a.status == kAckUnknownRun) {
      // the collector does not know the run (a new collector, or a new file): announce it again, once
      auto it = run_starts_.find(m.run_id);
      if (it == run_starts_.end() || repeated(unknown_marks_, m.run_id, 0)) continue;
      log_.warn("stream: the collector does not know run {}; announcing it again", m.run_id);
      send_pending(it->second);
      for (auto& p : pending_)
        if (p.run_id == m.run_id && p.kind != Kind::run_start) send_pending(p);
      continue;
    }
    const std::size_t before = pending_.size();
    std::erase_if(pending_, [&](const Pending& p) { return p.run_id == m.run_id && p.seq <= a.seq; });
    if (pending_.size() < before) last_progress_ = Clock::now();
    if (a.status == kAckResend && !repeated(resend_marks_, m.run_id, a.seq)) {
      // a later message came first (one was lost on the way): go back to the loss, once per loss
      for (auto& p : pending_)
        if (p.run_id == m.run_id) send_pending(p);
    }
  }
}

void StreamSink::give_up(const std::string& why) {
  log_.error("stream: {}; streaming stops, {} unacknowledged messages are not delivered", why, pending_.size());
  active_ = false;
  why_ = why;
  pending_.clear();
  sock_.close();
}

bool StreamSink::wait_for(std::size_t max_pending, double limit_s, bool first) {
  const auto t0 = Clock::now();
  auto last_note = t0;
  Clock::time_point stop_seen{};
  last_progress_ = t0;
  while (active_ && pending_.size() > max_pending) {
    pump(std::chrono::milliseconds(100));
    if (pending_.size() <= max_pending) break;
    service();
    if (opt_.stop && opt_.stop->load()) {  // interrupted: a short grace for the last acks, then go
      if (stop_seen == Clock::time_point{}) stop_seen = Clock::now();
      if (seconds_since(stop_seen) > opt_.ack_timeout) {
        give_up("interrupted while waiting for the collector");
        return false;
      }
    }
    if (first && !acknowledged_once_ && seconds_since(t0) > opt_.connect_timeout) {
      log_.warn(
          "stream: no collector answered at {} within {:g} s; streaming stops (start `siloflow "
          "collect` first, or set stream.enabled = false)",
          opt_.endpoint, opt_.connect_timeout);
      active_ = false;
      pending_.clear();
      sock_.close();
      return false;
    }
    if (seconds_since(last_note) > 10.0) {
      log_.warn("stream: waiting for the collector at {} ({} unacknowledged, {:.0f} s)", opt_.endpoint, pending_.size(),
                seconds_since(t0));
      last_note = Clock::now();
    }
    if (seconds_since(last_progress_) > limit_s) {
      give_up("the collector at " + opt_.endpoint + " has taken nothing for " + std::to_string(int(limit_s)) + " s");
      return false;
    }
  }
  return active_;
}

void StreamSink::do_write(const MessageView& m) {
  if (!active_) return;
  if (m.kind == Kind::heartbeat) {  // not kept: a heartbeat lost is replaced by the next
    send(sock_, m, true);
    pump(std::chrono::milliseconds(0));
    return;
  }
  Pending p;
  p.kind = m.kind;
  p.run_id = m.run_id;
  p.seq = m.seq;
  p.body = std::string(m.body);
  for (const auto& a : m.arrays) {
    const auto* b = static_cast<const std::byte*>(a.data);
    p.meta.push_back(a);
    p.arrays.emplace_back(b, b + a.bytes());
  }
  if (pending_.empty()) last_ack_ = Clock::now();
  pending_.push_back(std::move(p));
  send_pending(pending_.back());
  if (m.kind == Kind::run_start) run_starts_[m.run_id] = pending_.back();
  if (m.kind == Kind::run_start && !acknowledged_once_) {
    wait_for(0, opt_.connect_timeout + 1.0, true);
    return;
  }
  pump(std::chrono::milliseconds(0));
  service();
  if (pending_.size() >= static_cast<std::size_t>(opt_.window)) {
    ++waits_;
    wait_for(static_cast<std::size_t>(opt_.window) - 1, opt_.wait_limit, false);
  }
}

void StreamSink::flush() {
  if (active_) wait_for(0, opt_.wait_limit, false);
}

std::vector<std::string> StreamSink::take_controls() {
  if (active_) pump(std::chrono::milliseconds(0));
  return std::exchange(controls_, {});
}

PublishSink::PublishSink(zmq::context_t& ctx, PublishOptions opt, const CurveKeys* keys)
    : sock_(ctx, zmq::socket_type::pub) {
  sock_.set(zmq::sockopt::sndhwm, opt.high_water_mark);
  sock_.set(zmq::sockopt::linger, 0);
  bind_endpoint(sock_, opt.endpoint, keys, "monitor endpoint");
}

void PublishSink::do_write(const MessageView& m) {
  send(sock_, m, true);  // PUB never blocks: past the high-water mark ZeroMQ drops, silently
}

}  // namespace siloflow::proto
