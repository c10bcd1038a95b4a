#include "siloflow/proto/sink.hpp"

#include <cstring>
#include <stdexcept>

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

}  // namespace siloflow::proto
