// libFuzzer target for the wire decoder: the input is split into frames (each
// prefixed by a 2-byte little-endian length) and decoded; a message that
// decodes is also taken apart as the collector does. Nothing may crash, hang
// or read out of bounds (build with -DSILOFLOW_FUZZ=ON using clang; see
// docs/protocol.md "Fuzzing").
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "siloflow/proto/messages.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace siloflow::proto;
  std::vector<Frame> frames;
  std::size_t at = 0;
  while (at + 2 <= size && frames.size() < 70) {
    std::uint16_t len;
    std::memcpy(&len, data + at, 2);
    at += 2;
    len = static_cast<std::uint16_t>(std::min<std::size_t>(len, size - at));
    frames.emplace_back(reinterpret_cast<const std::byte*>(data + at), len);
    at += len;
  }
  const Decoded d = decode(frames);
  if (!d.ok) return 0;
  try {
    switch (d.message.kind) {
      case Kind::snapshot:
        (void)view_snapshot(d.message);
        (void)to_snapshot(d.message);
        break;
      case Kind::run_start: (void)parse_run_info(d.message.body); break;
      case Kind::run_end: (void)parse_run_end(d.message.body); break;
      case Kind::heartbeat: (void)parse_heartbeat_body(d.message.body); break;
      case Kind::ack: (void)parse_ack_body(d.message.body); break;
      default: break;
    }
  } catch (const std::invalid_argument&) {
    // a clear error for a well-framed message with a bad body: expected
  }
  return 0;
}
