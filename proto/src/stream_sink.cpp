#include "siloflow/proto/stream_sink.hpp"

#include <spdlog/logger.h>

#include <stdexcept>

#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/zmq_io.hpp"

namespace siloflow::proto {
namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
}  // namespace

StreamSink::StreamSink(zmq::context_t& ctx, StreamOptions opt, spdlog::logger& log)
    : sock_(ctx, zmq::socket_type::dealer), opt_(std::move(opt)), log_(log), last_ack_(Clock::now()) {
  if (opt_.window < 1) throw std::invalid_argument("stream.window: must be >= 1");
  sock_.set(zmq::sockopt::linger, 0);
  sock_.set(zmq::sockopt::sndhwm, 0);  // the window bounds the queue, not the socket
  connect_endpoint(sock_, opt_.endpoint, opt_.server_public_key);
}

StreamSink::~StreamSink() = default;

void StreamSink::send_pending(const Pending& p) {
  zmq::message_t h(p.header.data(), p.header.size());
  sock_.send(h, p.arrays.empty() ? zmq::send_flags::none : zmq::send_flags::sndmore);
  for (std::size_t i = 0; i < p.arrays.size(); ++i) {
    zmq::message_t a(p.arrays[i].data(), p.arrays[i].size());
    sock_.send(a, i + 1 == p.arrays.size() ? zmq::send_flags::none : zmq::send_flags::sndmore);
  }
}

bool StreamSink::pump(std::chrono::milliseconds wait) {
  bool any = false;
  zmq::pollitem_t item{sock_.handle(), 0, ZMQ_POLLIN, 0};
  if (proto::poll(&item, 1, wait) <= 0) return false;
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
    any = true;
    acknowledged_once_ = true;
    last_ack_ = Clock::now();
    if (a.status == kAckUnknownRun) {
      // the collector does not know the run (a new collector, or a new file): start it again
      auto it = run_starts_.find(m.run_id);
      if (it != run_starts_.end()) {
        log_.warn("stream: the collector does not know run {}; sending its run_start and {} unacknowledged "
                  "messages again",
                  m.run_id, pending_.size());
        send_pending(it->second);
        for (const auto& p : pending_)
          if (p.run_id == m.run_id && p.seq != it->second.seq) send_pending(p);
        resent_ += pending_.size();
      }
      continue;
    }
    std::erase_if(pending_, [&](const Pending& p) { return p.run_id == m.run_id && p.seq <= a.seq; });
    if (a.status == kAckResend) {
      // one message was lost on the way (a collector restarted while it was in flight): go back to it,
      // once per loss (the collector asks again for every later message that arrives first)
      auto& last = resend_marks_[m.run_id];
      if (last.first == a.seq && seconds_since(last.second) < opt_.ack_timeout) continue;
      last = {a.seq, Clock::now()};
      for (const auto& p : pending_)
        if (p.run_id == m.run_id) {
          send_pending(p);
          ++resent_;
        }
    }
  }
  return any;
}

void StreamSink::give_up(const std::string& why) {
  log_.error("stream: {}; streaming stops, {} unacknowledged messages are not delivered (the run goes on)", why,
             pending_.size());
  active_ = false;
  pending_.clear();
  sock_.close();
}

bool StreamSink::wait_for(std::size_t max_pending, double limit_s, bool first) {
  const auto t0 = Clock::now();
  auto last_note = t0;
  while (active_ && pending_.size() > max_pending) {
    const bool got = pump(std::chrono::milliseconds(100));
    if (got) continue;
    if (first && !acknowledged_once_ && seconds_since(t0) > opt_.connect_timeout) {
      log_.warn("stream: no collector answered at {} within {:g} s; running without streaming (start `siloflow "
                "collect` first, or set stream.enabled = false)",
                opt_.endpoint, opt_.connect_timeout);
      active_ = false;
      pending_.clear();
      sock_.close();
      return false;
    }
    if (seconds_since(last_ack_) > opt_.ack_timeout && !pending_.empty()) {
      for (const auto& p : pending_) send_pending(p);
      resent_ += pending_.size();
      last_ack_ = Clock::now();  // next resend after another timeout
    }
    if (seconds_since(last_note) > 10.0) {
      log_.warn("stream: waiting for the collector at {} ({} unacknowledged, {:.0f} s)", opt_.endpoint,
                pending_.size(), seconds_since(t0));
      last_note = Clock::now();
    }
    if (seconds_since(t0) > limit_s) {
      give_up("the collector at " + opt_.endpoint + " has not answered for " + std::to_string(int(limit_s)) + " s");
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
  p.run_id = m.run_id;
  p.seq = m.seq;
  p.header = encode_header(m);
  for (const auto& a : m.arrays) {
    const auto* b = static_cast<const std::byte*>(a.data);
    p.arrays.emplace_back(b, b + a.bytes());
  }
  send_pending(p);
  if (m.kind == Kind::run_start) run_starts_[m.run_id] = p;
  if (pending_.empty()) last_ack_ = Clock::now();
  pending_.push_back(std::move(p));
  if (m.kind == Kind::run_start && !acknowledged_once_) {
    wait_for(0, opt_.connect_timeout + 1.0, true);
    return;
  }
  pump(std::chrono::milliseconds(0));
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
  // PUB never blocks: past the high-water mark ZeroMQ drops; we count what we can see
  if (!send(sock_, m, true)) ++dropped_;
}

}  // namespace siloflow::proto
