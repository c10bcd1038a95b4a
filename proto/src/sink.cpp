#include "siloflow/proto/sink.hpp"

#include <cstring>
#include <stdexcept>

#include "siloflow/proto/run_stream.hpp"

namespace siloflow::proto {

void Sink::write(const MessageView& m) {
  if (!known_kind(static_cast<std::uint16_t>(m.kind)))
    throw std::invalid_argument("sink: message of unknown kind " + std::to_string(static_cast<int>(m.kind)));
  if (m.run_id.empty() && m.kind != Kind::field_request && m.kind != Kind::field_request_end)
    throw std::invalid_argument(std::string("sink: ") + std::string(kind_name(m.kind)) + " message without a run id");
  do_write(m);
  ++messages_;
  bytes_ += m.body.size();
  for (const auto& a : m.arrays) bytes_ += a.bytes();
}

std::vector<Frame> MemorySink::Stored::frames() const {
  std::vector<Frame> f{Frame(header)};
  for (const auto& a : arrays) f.emplace_back(a);
  return f;
}

void MemorySink::do_write(const MessageView& m) {
  Stored s;
  s.header = encode_header(m);
  for (const auto& a : m.arrays) {
    const auto* p = static_cast<const std::byte*>(a.data);
    s.arrays.emplace_back(p, p + a.bytes());
  }
  stored_.push_back(std::move(s));
}

std::vector<MessageView> MemorySink::decoded() const {
  std::vector<MessageView> out;
  for (const auto& s : stored_) {
    const auto frames = s.frames();
    Decoded d = decode(frames);
    if (!d.ok) throw std::runtime_error("MemorySink: stored message does not decode: " + d.error);
    out.push_back(std::move(d.message));
  }
  return out;
}

void RunStream::start(const RunInfo& info) {
  const std::string body = run_info_json(info);
  MessageView m = body_message(Kind::run_start, run_id_, body);
  m.seq = 0;  // a restarted run announces itself again with the same number
  if (next_ == 0) next_ = 1;
  sink_.write(m);
}

void RunStream::snapshot(const SnapshotHeader& h, const SnapshotArrays& a) {
  std::string body;
  MessageView m = snapshot_message(run_id_, h, a, body);
  m.seq = next_++;
  sink_.write(m);
}

void RunStream::heartbeat(const Heartbeat& h) {
  const std::string body = heartbeat_body(h);
  MessageView m = body_message(Kind::heartbeat, run_id_, body);
  m.seq = next_ == 0 ? 0 : next_ - 1;
  sink_.write(m);
}

void RunStream::end(const RunEnd& e) {
  const std::string body = run_end_json(e);
  MessageView m = body_message(Kind::run_end, run_id_, body);
  m.seq = next_++;
  sink_.write(m);
}

}  // namespace siloflow::proto
