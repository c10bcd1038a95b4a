#include "siloflow/proto/messages.hpp"

#include <sodium.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace siloflow::proto {
namespace {

using nlohmann::json;

template <class T> std::string pod_body(const T& v) {
  std::string s(sizeof v, '\0');
  std::memcpy(s.data(), &v, sizeof v);
  return s;
}
template <class T> T parse_pod(std::string_view body, const char* what) {
  if (body.size() != sizeof(T))
    throw std::invalid_argument(std::string(what) + " body is " + std::to_string(body.size()) + " bytes, expected " +
                                std::to_string(sizeof(T)));
  T v;
  std::memcpy(&v, body.data(), sizeof v);
  return v;
}
static_assert(sizeof(SnapshotHeader) == 56);
static_assert(sizeof(Heartbeat) == 24);
static_assert(sizeof(Ack) == 16);

json parse_object(std::string_view text, const char* what) {
  json j = json::parse(text.begin(), text.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) throw std::invalid_argument(std::string(what) + " body is not a JSON object");
  return j;
}

template <class T> void field(const json& j, const char* key, T& out, const char* what) {
  auto it = j.find(key);
  if (it == j.end()) return;  // optional: keep the default
  try {
    out = it->get<T>();
  } catch (const json::exception&) { throw std::invalid_argument(std::string(what) + "." + key + ": wrong type"); }
}

// An f64 or f32 array (checked by snapshot_layout) as owned doubles.
std::vector<double> widened(const ArrayView* a) {
  if (!a) return {};
  const std::size_t n = a->count;
  std::vector<double> v(n);
  const auto* bytes = static_cast<const std::byte*>(a->data);
  if (a->dtype == DType::f64) {
    if (n) std::memcpy(v.data(), bytes, n * sizeof(double));
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      float f;
      std::memcpy(&f, bytes + 4 * i, 4);
      v[i] = f;
    }
  }
  return v;
}

constexpr const char* kRealNames[6] = {"x", "y", "z", "vx", "vy", "vz"};

// Bounds of what a run may hold, generous beyond any real run: they keep forged or broken
// numbers (NaN, inf, 1e300) out of the recording and of the accumulators' sums and bins.
constexpr std::int64_t kMaxGrains = 10'000'000'000;          // a run's grains
constexpr std::int64_t kMaxCrossed = 1'000'000'000'000'000;  // |net crossings| of a run (1e15)
constexpr double kMaxPosition = 1e6;  // |x|, |y|, |z| [m]: a few of the largest silos (1e5 d, d < 1 m)
constexpr double kMaxSpeed = 1e6;     // |vx|, |vy|, |vz| [m/s]
constexpr double kMaxRadius = 1;      // [m]: run_start.d < 1 m

// A number in a message: 6 significant digits (std::to_string shows 1e-9 as 0.000000).
std::string shown(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// The first index i with v[i] outside [lo, hi] (NaN included), or v.size(). One pass that
// the compiler vectorises: the check costs about a read of the array.
std::size_t first_outside(std::span<const double> v, double lo, double hi) {
  bool bad = false;
  for (const double x : v) bad |= !(x >= lo && x <= hi);
  if (!bad) return v.size();
  std::size_t i = 0;
  while (v[i] >= lo && v[i] <= hi) ++i;
  return i;
}

}  // namespace

void check_snapshot(const SnapshotHeader& h, const SnapshotArrays& a) {
  if (h.step < 0) throw std::invalid_argument("snapshot.step = " + std::to_string(h.step) + ": must be >= 0");
  if (!std::isfinite(h.time)) throw std::invalid_argument("snapshot.time: must be finite");
  if (!std::isfinite(h.discharge_time)) throw std::invalid_argument("snapshot.discharge_time: must be finite");
  if (!std::isfinite(h.crossed_mass)) throw std::invalid_argument("snapshot.crossed_mass: must be finite");
  if (!(h.crossed >= -kMaxGrains && h.crossed <= kMaxGrains))
    throw std::invalid_argument("snapshot.crossed = " + std::to_string(h.crossed) + ": must be in [-1e10, 1e10]");
  const auto within = [](std::span<const double> v, double lo, double hi, const char* name, const char* range) {
    const std::size_t i = first_outside(v, lo, hi);
    if (i < v.size())
      throw std::invalid_argument(std::string("snapshot.") + name + " of grain " + std::to_string(i) + " = " +
                                  shown(v[i]) + ": must be " + range);
  };
  const std::span<const double> real[6] = {a.x, a.y, a.z, a.vx, a.vy, a.vz};
  for (std::size_t k = 0; k < 3; ++k) within(real[k], -kMaxPosition, kMaxPosition, kRealNames[k], "in [-1e6, 1e6] m");
  for (std::size_t k = 3; k < 6; ++k) within(real[k], -kMaxSpeed, kMaxSpeed, kRealNames[k], "in [-1e6, 1e6] m/s");
  within(a.radius, std::numeric_limits<double>::denorm_min(), kMaxRadius, "radius", "in (0, 1] m");
}

namespace {
std::string hex(const unsigned char* b, std::size_t n) {
  static constexpr char digits[] = "0123456789abcdef";
  std::string t;
  t.reserve(2 * n);
  for (std::size_t i = 0; i < n; ++i) {
    t += digits[b[i] >> 4];
    t += digits[b[i] & 15];
  }
  return t;
}
void init_sodium() {
  if (sodium_init() < 0) throw std::runtime_error("libsodium could not be initialised (no randomness source?)");
}
}  // namespace

std::string make_run_token() {
  init_sodium();
  unsigned char b[16];
  randombytes_buf(b, sizeof b);
  return hex(b, sizeof b);
}

std::string token_digest(const std::string& token) {
  if (token.empty()) return "";
  init_sodium();
  unsigned char h[32];
  crypto_generichash(h, sizeof h, reinterpret_cast<const unsigned char*>(token.data()), token.size(), nullptr, 0);
  return hex(h, sizeof h);
}

bool valid_run_id(std::string_view id) {
  return !id.empty() && id.size() <= 128 &&
         std::all_of(id.begin(), id.end(), [](char c) { return c > 0x20 && c < 0x7f; });
}

std::string run_info_json(const RunInfo& r) {
  json j = {{"run_id", r.run_id},
            {"source", r.source},
            {"code_version", r.code_version},
            {"dim", r.dim},
            {"d", r.d},
            {"aperture_radius", r.aperture_radius},
            {"silo_radius", r.silo_radius},
            {"density", r.density},
            {"gravity", r.gravity},
            {"dt", r.dt},
            {"snapshot_every", r.snapshot_every},
            {"snapshot_interval", r.snapshot_interval},
            {"seed", r.seed},
            {"particles", r.particles},
            {"config_toml", r.config_toml}};
  if (!r.token.empty()) j["token"] = r.token;
  if (!r.token_digest.empty()) j["token_digest"] = r.token_digest;
  return j.dump();
}

RunInfo parse_run_info(std::string_view text) {
  const json j = parse_object(text, "run_start");
  RunInfo r;
  const char* w = "run_start";
  field(j, "run_id", r.run_id, w);
  field(j, "source", r.source, w);
  field(j, "code_version", r.code_version, w);
  field(j, "dim", r.dim, w);
  field(j, "d", r.d, w);
  field(j, "aperture_radius", r.aperture_radius, w);
  field(j, "silo_radius", r.silo_radius, w);
  field(j, "density", r.density, w);
  field(j, "gravity", r.gravity, w);
  field(j, "dt", r.dt, w);
  field(j, "snapshot_every", r.snapshot_every, w);
  field(j, "snapshot_interval", r.snapshot_interval, w);
  field(j, "seed", r.seed, w);
  field(j, "particles", r.particles, w);
  field(j, "config_toml", r.config_toml, w);
  field(j, "token", r.token, w);
  if (!r.token.empty() && (r.token.size() < 32 || r.token.size() > 64 ||
                           r.token.find_first_not_of("0123456789abcdef") != std::string::npos))
    throw std::invalid_argument("run_start.token: must be 32-64 hex digits (or absent)");
  field(j, "token_digest", r.token_digest, w);
  if (r.token_digest.size() > 64) throw std::invalid_argument("run_start.token_digest: at most 64 characters");
  if (r.dim != 2 && r.dim != 3)
    throw std::invalid_argument("run_start.dim = " + std::to_string(r.dim) + ": must be 2 or 3");
  if (!(r.d > 0 && r.d < 1)) throw std::invalid_argument("run_start.d: must be in (0, 1) m");
  if (!(r.density > 0 && std::isfinite(r.density))) throw std::invalid_argument("run_start.density: must be > 0");
  // bounded so that grids built from them stay finite: at most 1e5 grain diameters
  if (!(r.aperture_radius >= 0 && r.aperture_radius <= 1e5 * r.d) ||
      !(r.silo_radius >= 0 && r.silo_radius <= 1e5 * r.d))
    throw std::invalid_argument("run_start.aperture_radius and silo_radius: must be in [0, 1e5 d]");
  if (!std::isfinite(r.gravity) || !std::isfinite(r.dt) || !std::isfinite(r.snapshot_interval) || r.dt < 0 ||
      r.snapshot_interval < 0)
    throw std::invalid_argument("run_start.gravity, dt, snapshot_interval: must be finite, dt and interval >= 0");
  if (r.snapshot_every < 0) throw std::invalid_argument("run_start.snapshot_every: must be >= 0");
  if (r.particles < 0 || r.particles > kMaxGrains)
    throw std::invalid_argument("run_start.particles = " + std::to_string(r.particles) + ": must be in [0, 1e10]");
  return r;
}

void check_run_geometry(const RunInfo& r) {
  if (!(r.aperture_radius < r.silo_radius))
    throw std::invalid_argument("run_start.aperture_radius = " + shown(r.aperture_radius) +
                                " m: must be < silo_radius = " + shown(r.silo_radius) + " m");
}

std::string run_end_json(const RunEnd& r) {
  json j = {{"reason", r.reason},
            {"steps", r.steps},
            {"time", r.time},
            {"snapshots", r.snapshots},
            {"crossed", r.crossed},
            {"crossed_mass", r.crossed_mass},
            {"discharge_time", r.discharge_time}};
  return j.dump();
}

RunEnd parse_run_end(std::string_view text) {
  const json j = parse_object(text, "run_end");
  RunEnd r;
  const char* w = "run_end";
  field(j, "reason", r.reason, w);
  field(j, "steps", r.steps, w);
  field(j, "time", r.time, w);
  field(j, "snapshots", r.snapshots, w);
  field(j, "crossed", r.crossed, w);
  field(j, "crossed_mass", r.crossed_mass, w);
  field(j, "discharge_time", r.discharge_time, w);
  if (std::find(kRunEndReasons.begin(), kRunEndReasons.end(), r.reason) == kRunEndReasons.end())
    throw std::invalid_argument("run_end.reason = \"" + r.reason.substr(0, 40) +
                                "\": must be completed, interrupted, stopped, stream_lost or failed");
  if (r.steps < 0) throw std::invalid_argument("run_end.steps = " + std::to_string(r.steps) + ": must be >= 0");
  if (r.snapshots < 0)
    throw std::invalid_argument("run_end.snapshots = " + std::to_string(r.snapshots) + ": must be >= 0");
  if (!(r.crossed >= -kMaxCrossed && r.crossed <= kMaxCrossed))
    throw std::invalid_argument("run_end.crossed = " + std::to_string(r.crossed) + ": must be in [-1e15, 1e15]");
  if (!std::isfinite(r.time)) throw std::invalid_argument("run_end.time: must be finite");
  if (!std::isfinite(r.crossed_mass)) throw std::invalid_argument("run_end.crossed_mass: must be finite");
  if (!std::isfinite(r.discharge_time)) throw std::invalid_argument("run_end.discharge_time: must be finite");
  return r;
}

std::string snapshot_body(const SnapshotHeader& h) { return pod_body(h); }
std::string heartbeat_body(const Heartbeat& h) { return pod_body(h); }
std::string ack_body(const Ack& a) { return pod_body(a); }
SnapshotHeader parse_snapshot_body(std::string_view b) { return parse_pod<SnapshotHeader>(b, "snapshot"); }
Heartbeat parse_heartbeat_body(std::string_view b) { return parse_pod<Heartbeat>(b, "heartbeat"); }
Ack parse_ack_body(std::string_view b) { return parse_pod<Ack>(b, "ack"); }

SnapshotArrays arrays_of(const Snapshot& s) { return {s.id, s.x, s.y, s.z, s.vx, s.vy, s.vz, s.radius}; }

MessageView snapshot_message(std::string run_id, const SnapshotHeader& h, const SnapshotArrays& a, std::string& body) {
  const std::size_t n = h.count;
  for (auto sz : {a.id.size(), a.x.size(), a.y.size(), a.z.size(), a.vx.size(), a.vy.size(), a.vz.size()})
    if (sz != n) throw std::invalid_argument("snapshot_message: array lengths differ from the count");
  if (!a.radius.empty() && a.radius.size() != n) throw std::invalid_argument("snapshot_message: radius length");
  body = snapshot_body(h);
  MessageView m;
  m.kind = Kind::snapshot;
  m.run_id = std::move(run_id);
  m.body = body;
  m.arrays = {ArrayView::of<std::int64_t>("id", a.id), ArrayView::of<double>("x", a.x),
              ArrayView::of<double>("y", a.y),         ArrayView::of<double>("z", a.z),
              ArrayView::of<double>("vx", a.vx),       ArrayView::of<double>("vy", a.vy),
              ArrayView::of<double>("vz", a.vz)};
  if (!a.radius.empty()) m.arrays.push_back(ArrayView::of<double>("radius", a.radius));
  return m;
}

SnapshotLayout snapshot_layout(const MessageView& m) {
  if (m.kind != Kind::snapshot)
    throw std::invalid_argument("snapshot_layout: a " + std::string(kind_name(m.kind)) + " message");
  SnapshotLayout l;
  l.header = parse_snapshot_body(m.body);
  const std::uint64_t n = l.header.count;
  // each array once (m.array() finds the first: a second x would travel unchecked); a handful of names
  for (std::size_t i = 0; i < m.arrays.size(); ++i)
    for (std::size_t k = 0; k < i; ++k)
      if (m.arrays[i].name == m.arrays[k].name)
        throw std::invalid_argument("snapshot: array " + m.arrays[i].name.substr(0, 16) + " twice");
  l.id = m.array("id");
  if (!l.id) throw std::invalid_argument("snapshot: array id missing");
  if (l.id->dtype != DType::i64 || l.id->width != 1 || l.id->count != n)
    throw std::invalid_argument("snapshot: array id must be " + std::to_string(n) + " x i64");
  auto real = [&](const char* name, bool required) -> const ArrayView* {
    const ArrayView* a = m.array(name);
    if (!a) {
      if (required) throw std::invalid_argument(std::string("snapshot: array ") + name + " missing");
      return nullptr;
    }
    if (a->width != 1 || a->count != n)
      throw std::invalid_argument(std::string("snapshot: array ") + name + " has " + std::to_string(a->count) + " x " +
                                  std::to_string(a->width) + " elements, the header says " + std::to_string(n));
    if (a->dtype != DType::f64 && a->dtype != DType::f32)
      throw std::invalid_argument(std::string("snapshot: array ") + name + " is " + std::string(dtype_name(a->dtype)) +
                                  ", expected f64 or f32");
    return a;
  };
  for (std::size_t k = 0; k < 6; ++k) l.real[k] = real(kRealNames[k], true);
  l.radius = real("radius", false);
  return l;
}

Snapshot to_snapshot(const MessageView& m) {
  const SnapshotLayout l = snapshot_layout(m);
  Snapshot s;
  s.run_id = m.run_id;
  s.seq = m.seq;
  s.header = l.header;
  s.id.resize(l.header.count);
  if (l.header.count) std::memcpy(s.id.data(), l.id->data, l.header.count * sizeof(std::int64_t));
  std::vector<double>* out[6] = {&s.x, &s.y, &s.z, &s.vx, &s.vy, &s.vz};
  for (std::size_t k = 0; k < 6; ++k) *out[k] = widened(l.real[k]);
  s.radius = widened(l.radius);
  check_snapshot(s.header, arrays_of(s));
  return s;
}

SnapshotRef view_snapshot(const MessageView& m) {
  const SnapshotLayout l = snapshot_layout(m);
  SnapshotRef r;
  r.header = l.header;
  auto aligned = [](const ArrayView* a, std::size_t align) {
    return reinterpret_cast<std::uintptr_t>(a->data) % align == 0;
  };
  bool direct = aligned(l.id, alignof(std::int64_t));
  for (const ArrayView* a : l.real) direct = direct && a->dtype == DType::f64 && aligned(a, alignof(double));
  if (l.radius) direct = direct && l.radius->dtype == DType::f64 && aligned(l.radius, alignof(double));
  if (!direct) {  // f32 or unaligned: convert
    r.owned = to_snapshot(m);
    r.arrays = arrays_of(r.owned);
    return r;
  }
  r.arrays.id = l.id->as<std::int64_t>();
  std::span<const double>* out[6] = {&r.arrays.x, &r.arrays.y, &r.arrays.z, &r.arrays.vx, &r.arrays.vy, &r.arrays.vz};
  for (std::size_t k = 0; k < 6; ++k) *out[k] = l.real[k]->as<double>();
  if (l.radius) r.arrays.radius = l.radius->as<double>();
  check_snapshot(r.header, r.arrays);
  return r;
}

MessageView body_message(Kind k, std::string run_id, std::string_view body) {
  MessageView m;
  m.kind = k;
  m.run_id = std::move(run_id);
  m.body = body;
  return m;
}

}  // namespace siloflow::proto
