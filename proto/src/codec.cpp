#include "siloflow/proto/codec.hpp"

#include <xxhash.h>

#include <bit>
#include <cstring>
#include <stdexcept>

namespace siloflow::proto {
namespace {

static_assert(std::endian::native == std::endian::little, "the wire format is little-endian; so is this code");

template <class T> void put(std::vector<std::byte>& out, std::size_t at, T v) {
  std::memcpy(out.data() + at, &v, sizeof v);
}
template <class T> T get(const std::byte* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// prefix offsets
constexpr std::size_t kOffMagic = 0, kOffVersion = 4, kOffKind = 6, kOffSeq = 8, kOffChecksum = 16, kOffHeaderLen = 24,
                      kOffRunIdLen = 28, kOffNArrays = 30, kOffBodyLen = 32;

std::uint64_t checksum(std::span<const std::byte> header, std::span<const Frame> arrays) {
  XXH3_state_t* st = XXH3_createState();
  XXH3_64bits_reset(st);
  XXH3_64bits_update(st, header.data(), kOffChecksum);
  const std::uint64_t zero = 0;
  XXH3_64bits_update(st, &zero, sizeof zero);
  XXH3_64bits_update(st, header.data() + kOffChecksum + 8, header.size() - kOffChecksum - 8);
  for (const auto& f : arrays) XXH3_64bits_update(st, f.data(), f.size());
  const std::uint64_t h = XXH3_64bits_digest(st);
  XXH3_freeState(st);
  return h;
}

bool printable(std::string_view s) {
  for (unsigned char c : s)
    if (c < 0x20 || c > 0x7e) return false;
  return true;
}

}  // namespace

std::string_view kind_name(Kind k) {
  switch (k) {
    case Kind::run_start: return "run_start";
    case Kind::snapshot: return "snapshot";
    case Kind::heartbeat: return "heartbeat";
    case Kind::run_end: return "run_end";
    case Kind::ack: return "ack";
    case Kind::field_update: return "field_update";
    case Kind::field_request: return "field_request";
    case Kind::field_request_end: return "field_request_end";
    case Kind::control: return "control";
  }
  return "unknown";
}

bool known_kind(std::uint16_t k) { return kind_name(static_cast<Kind>(k)) != "unknown"; }

std::size_t dtype_size(DType t) {
  switch (t) {
    case DType::f32:
    case DType::i32:
    case DType::u32: return 4;
    case DType::f64:
    case DType::i64:
    case DType::u64: return 8;
    case DType::u8: return 1;
  }
  return 0;
}

std::string_view dtype_name(DType t) {
  switch (t) {
    case DType::f32: return "f32";
    case DType::f64: return "f64";
    case DType::i32: return "i32";
    case DType::i64: return "i64";
    case DType::u8: return "u8";
    case DType::u32: return "u32";
    case DType::u64: return "u64";
  }
  return "unknown";
}

const ArrayView* MessageView::array(std::string_view name) const {
  for (const auto& a : arrays)
    if (a.name == name) return &a;
  return nullptr;
}

std::vector<std::byte> encode_header(const MessageView& m) {
  if (m.run_id.size() > kMaxRunIdBytes || !printable(m.run_id))
    throw std::invalid_argument("run id '" + m.run_id + "': must be 0 to 128 printable ASCII characters");
  if (m.arrays.size() > kMaxArrays)
    throw std::invalid_argument("message has " + std::to_string(m.arrays.size()) + " arrays; at most 64");
  if (m.body.size() > kMaxBodyBytes) throw std::invalid_argument("message body over 16 MiB");
  const std::size_t len = kPrefixBytes + m.run_id.size() + m.body.size() + kDescriptorBytes * m.arrays.size();
  std::vector<std::byte> h(len, std::byte{0});
  put<std::uint32_t>(h, kOffMagic, kMagic);
  put<std::uint16_t>(h, kOffVersion, kVersion);
  put<std::uint16_t>(h, kOffKind, static_cast<std::uint16_t>(m.kind));
  put<std::uint64_t>(h, kOffSeq, m.seq);
  put<std::uint32_t>(h, kOffHeaderLen, static_cast<std::uint32_t>(len));
  put<std::uint16_t>(h, kOffRunIdLen, static_cast<std::uint16_t>(m.run_id.size()));
  put<std::uint16_t>(h, kOffNArrays, static_cast<std::uint16_t>(m.arrays.size()));
  put<std::uint32_t>(h, kOffBodyLen, static_cast<std::uint32_t>(m.body.size()));
  std::size_t at = kPrefixBytes;
  std::memcpy(h.data() + at, m.run_id.data(), m.run_id.size());
  at += m.run_id.size();
  if (!m.body.empty()) std::memcpy(h.data() + at, m.body.data(), m.body.size());
  at += m.body.size();
  std::vector<Frame> frames;
  for (const auto& a : m.arrays) {
    if (a.name.empty() || a.name.size() > kArrayNameBytes || !printable(a.name))
      throw std::invalid_argument("array name '" + a.name + "': must be 1 to 16 printable ASCII characters");
    if (dtype_size(a.dtype) == 0 || a.width == 0 || a.width > 255)
      throw std::invalid_argument("array " + a.name + ": bad element type or width");
    std::memcpy(h.data() + at, a.name.data(), a.name.size());
    put<std::uint8_t>(h, at + 16, static_cast<std::uint8_t>(a.dtype));
    put<std::uint8_t>(h, at + 17, static_cast<std::uint8_t>(a.width));
    put<std::uint64_t>(h, at + 24, a.count);
    at += kDescriptorBytes;
    frames.emplace_back(static_cast<const std::byte*>(a.data), a.bytes());
  }
  put<std::uint64_t>(h, kOffChecksum, checksum(h, frames));
  return h;
}

Decoded decode(std::span<const Frame> frames) {
  Decoded r;
  auto fail = [&](std::string e) {
    r.ok = false;
    r.error = std::move(e);
    return r;
  };
  if (frames.empty()) return fail("empty message (no frames)");
  const Frame h = frames[0];
  if (h.size() < kPrefixBytes)
    return fail("header frame is " + std::to_string(h.size()) + " bytes, shorter than the 40-byte prefix");
  const std::byte* p = h.data();
  if (get<std::uint32_t>(p + kOffMagic) != kMagic) return fail("bad magic: not a siloflow message");
  const auto version = get<std::uint16_t>(p + kOffVersion);
  if (version != kVersion)
    return fail("protocol version " + std::to_string(version) + ", this build speaks version " +
                std::to_string(kVersion));
  const auto kind = get<std::uint16_t>(p + kOffKind);
  if (!known_kind(kind)) return fail("unknown message kind " + std::to_string(kind));
  const auto header_len = get<std::uint32_t>(p + kOffHeaderLen);
  const auto run_id_len = get<std::uint16_t>(p + kOffRunIdLen);
  const auto n_arrays = get<std::uint16_t>(p + kOffNArrays);
  const auto body_len = get<std::uint32_t>(p + kOffBodyLen);
  if (header_len != h.size())
    return fail("header frame is " + std::to_string(h.size()) + " bytes, its prefix says " +
                std::to_string(header_len));
  if (run_id_len > kMaxRunIdBytes) return fail("run id length " + std::to_string(run_id_len) + " over 128");
  if (n_arrays > kMaxArrays) return fail(std::to_string(n_arrays) + " arrays, over 64");
  if (body_len > kMaxBodyBytes) return fail("body length " + std::to_string(body_len) + " over 16 MiB");
  const std::size_t expect = kPrefixBytes + run_id_len + std::size_t{body_len} + kDescriptorBytes * n_arrays;
  if (expect != h.size())
    return fail("header frame is " + std::to_string(h.size()) + " bytes; run id, body and " + std::to_string(n_arrays) +
                " descriptors need " + std::to_string(expect));
  if (frames.size() != 1u + n_arrays)
    return fail("message has " + std::to_string(frames.size()) + " frames, its header says 1 + " +
                std::to_string(n_arrays));
  MessageView& m = r.message;
  m.kind = static_cast<Kind>(kind);
  m.seq = get<std::uint64_t>(p + kOffSeq);
  std::size_t at = kPrefixBytes;
  m.run_id.assign(reinterpret_cast<const char*>(p + at), run_id_len);
  if (!printable(m.run_id)) return fail("run id has non-printable bytes");
  at += run_id_len;
  m.body = std::string_view(reinterpret_cast<const char*>(p + at), body_len);
  at += body_len;
  for (std::size_t i = 0; i < n_arrays; ++i, at += kDescriptorBytes) {
    ArrayView a;
    const char* name = reinterpret_cast<const char*>(p + at);
    a.name.assign(name, strnlen(name, kArrayNameBytes));
    if (a.name.empty() || !printable(a.name)) return fail("array " + std::to_string(i) + ": bad name");
    a.dtype = static_cast<DType>(get<std::uint8_t>(p + at + 16));
    a.width = get<std::uint8_t>(p + at + 17);
    a.count = get<std::uint64_t>(p + at + 24);
    const std::size_t es = dtype_size(a.dtype);
    if (es == 0) return fail("array " + a.name + ": unknown element type " + std::to_string(int(a.dtype)));
    if (a.width == 0) return fail("array " + a.name + ": width 0");
    const Frame f = frames[1 + i];
    if (a.count > f.size() || a.count * a.width * es != f.size())
      return fail("frame " + std::to_string(1 + i) + " (" + a.name + "): " + std::to_string(f.size()) +
                  " bytes, its descriptor says " + std::to_string(a.count) + " x " + std::to_string(a.width) + " " +
                  std::string(dtype_name(a.dtype)));
    a.data = f.data();
    m.arrays.push_back(std::move(a));
  }
  const std::uint64_t want = get<std::uint64_t>(p + kOffChecksum);
#ifndef SILOFLOW_FUZZING  // the fuzzer build skips the checksum so mutations reach the body parsers
  if (checksum(h, frames.subspan(1)) != want) return fail("checksum mismatch: the message was corrupted");
#else
  (void)want;
#endif
  r.ok = true;
  return r;
}

}  // namespace siloflow::proto
