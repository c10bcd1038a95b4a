#pragma once
// The wire format of the siloflow pipeline (docs/protocol.md is its reference).
//
// A message is a ZeroMQ multipart message: one header frame, then one frame per
// array. The header frame is a fixed 40-byte prefix (magic, version, kind,
// sequence number, checksum, lengths), the run id, a kind-specific body, and one
// 32-byte descriptor per array (name, element type, width, count). Arrays are
// contiguous little-endian element buffers, never encoded per particle. The
// checksum is XXH3-64 over the header frame (checksum field zeroed) followed by
// every array frame in order.
//
// This library depends on nothing else of siloflow's (and not on ZeroMQ: frames
// are plain byte spans; the transport copies them into its own messages).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace siloflow::proto {

inline constexpr std::uint32_t kMagic = 0x574C4653;  // bytes "SFLW" on the wire
inline constexpr std::uint16_t kVersion = 1;
inline constexpr std::size_t kPrefixBytes = 40;
inline constexpr std::size_t kDescriptorBytes = 32;
inline constexpr std::size_t kMaxRunIdBytes = 128;
inline constexpr std::size_t kMaxArrays = 64;
inline constexpr std::size_t kMaxBodyBytes = std::size_t{1} << 24;  // 16 MiB
inline constexpr std::size_t kArrayNameBytes = 16;

enum class Kind : std::uint16_t {
  run_start = 1,           // sim -> collector: every parameter of the run (JSON body)
  snapshot = 2,            // sim -> collector: one snapshot of the grains (binary body + arrays)
  heartbeat = 3,           // sim -> collector: alive, where the run is (binary body)
  run_end = 4,             // sim -> collector: why and where the run ended (JSON body)
  ack = 5,                 // collector -> sim: snapshots recorded up to a sequence number
  field_update = 16,       // collector -> analyzers: a run's current fields (JSON body + arrays)
  field_request = 17,      // analyzer -> collector: send me every run's current fields now
  field_request_end = 18,  // collector -> analyzer: the reply to a field_request is complete
  control = 19,            // analyzer -> collector -> sim: e.g. stop a converged run (JSON body)
};
std::string_view kind_name(Kind k);  // "snapshot", ...; "unknown" otherwise
bool known_kind(std::uint16_t k);

enum class DType : std::uint8_t { f32 = 1, f64 = 2, i32 = 3, i64 = 4, u8 = 5, u32 = 6, u64 = 7 };
std::size_t dtype_size(DType t);  // 0 for an unknown type
std::string_view dtype_name(DType t);
template <class T> constexpr DType dtype_of();
template <> constexpr DType dtype_of<float>() { return DType::f32; }
template <> constexpr DType dtype_of<double>() { return DType::f64; }
template <> constexpr DType dtype_of<std::int32_t>() { return DType::i32; }
template <> constexpr DType dtype_of<std::int64_t>() { return DType::i64; }
template <> constexpr DType dtype_of<std::uint8_t>() { return DType::u8; }
template <> constexpr DType dtype_of<std::uint32_t>() { return DType::u32; }
template <> constexpr DType dtype_of<std::uint64_t>() { return DType::u64; }

// One array as it travels: `count` elements of `width` components of `dtype`,
// `data` pointing at count*width*dtype_size(dtype) bytes owned elsewhere.
struct ArrayView {
  std::string name;  // at most 16 ASCII bytes
  DType dtype = DType::f64;
  std::uint32_t width = 1;
  std::uint64_t count = 0;
  const void* data = nullptr;

  std::size_t bytes() const { return static_cast<std::size_t>(count) * width * dtype_size(dtype); }
  template <class T> std::span<const T> as() const {  // caller checked dtype_of<T>() == dtype
    return {static_cast<const T*>(data), static_cast<std::size_t>(count) * width};
  }
  template <class T> static ArrayView of(std::string n, std::span<const T> v, std::uint32_t w = 1) {
    return {std::move(n), dtype_of<T>(), w, v.size() / w, v.data()};
  }
};

// A message, decoded or about to be encoded. Array data and the body are
// referenced, not owned: a decoded message points into the received frames.
struct MessageView {
  Kind kind = Kind::heartbeat;
  std::uint64_t seq = 0;
  std::string run_id;
  std::string_view body;
  std::vector<ArrayView> arrays;

  const ArrayView* array(std::string_view name) const;  // nullptr if absent
};

// A byte span of one received frame.
using Frame = std::span<const std::byte>;

// Encodes the header frame (the arrays travel as they are, frames 1..n).
// Throws std::invalid_argument for a message that cannot be encoded (too long
// a run id, an array name over 16 bytes, too many arrays).
std::vector<std::byte> encode_header(const MessageView& m);

// Decoding never throws: it returns the message, or an error that names what is
// wrong ("frame 3 (vz): 799 bytes, descriptor says 800").
struct Decoded {
  bool ok = false;
  MessageView message;
  std::string error;
};
Decoded decode(std::span<const Frame> frames);

}  // namespace siloflow::proto
