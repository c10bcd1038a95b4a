#include "siloflow/proto/messages.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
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
  } catch (const json::exception&) {
    throw std::invalid_argument(std::string(what) + "." + key + ": wrong type");
  }
}

// f64 arrays, or f32 widened; a wrong or missing array names itself.
std::vector<double> real_array(const MessageView& m, const char* name, std::uint64_t n, bool required) {
  const ArrayView* a = m.array(name);
  if (!a) {
    if (required) throw std::invalid_argument(std::string("snapshot: array ") + name + " missing");
    return {};
  }
  if (a->width != 1 || a->count != n)
    throw std::invalid_argument(std::string("snapshot: array ") + name + " has " + std::to_string(a->count) + " x " +
                                std::to_string(a->width) + " elements, the header says " + std::to_string(n));
  if (a->dtype == DType::f64) {
    auto s = a->as<double>();
    std::vector<double> v(n);
    if (n) std::memcpy(v.data(), s.data(), n * sizeof(double));
    return v;
  }
  if (a->dtype == DType::f32) {
    auto s = a->as<float>();
    std::vector<double> v(n);
    for (std::size_t i = 0; i < n; ++i) {
      float f;
      std::memcpy(&f, reinterpret_cast<const std::byte*>(s.data()) + 4 * i, 4);
      v[i] = f;
    }
    return v;
  }
  throw std::invalid_argument(std::string("snapshot: array ") + name + " is " + std::string(dtype_name(a->dtype)) +
                              ", expected f64 or f32");
}

}  // namespace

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
  if (r.dim != 2 && r.dim != 3) throw std::invalid_argument("run_start.dim = " + std::to_string(r.dim) + ": must be 2 or 3");
  if (!(r.d > 0 && r.d < 1)) throw std::invalid_argument("run_start.d: must be in (0, 1) m");
  if (!(r.density > 0 && std::isfinite(r.density))) throw std::invalid_argument("run_start.density: must be > 0");
  // bounded so that grids built from them stay finite: at most 1e5 grain diameters
  if (!(r.aperture_radius >= 0 && r.aperture_radius <= 1e5 * r.d) || !(r.silo_radius >= 0 && r.silo_radius <= 1e5 * r.d))
    throw std::invalid_argument("run_start.aperture_radius and silo_radius: must be in [0, 1e5 d]");
  if (!std::isfinite(r.gravity) || !std::isfinite(r.dt) || !std::isfinite(r.snapshot_interval) || r.dt < 0 ||
      r.snapshot_interval < 0)
    throw std::invalid_argument("run_start.gravity, dt, snapshot_interval: must be finite, dt and interval >= 0");
  return r;
}

std::string run_end_json(const RunEnd& r) {
  json j = {{"reason", r.reason},       {"steps", r.steps},       {"time", r.time},
            {"snapshots", r.snapshots}, {"crossed", r.crossed},   {"crossed_mass", r.crossed_mass},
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
  return r;
}

std::string snapshot_body(const SnapshotHeader& h) { return pod_body(h); }
std::string heartbeat_body(const Heartbeat& h) { return pod_body(h); }
std::string ack_body(const Ack& a) { return pod_body(a); }
SnapshotHeader parse_snapshot_body(std::string_view b) { return parse_pod<SnapshotHeader>(b, "snapshot"); }
Heartbeat parse_heartbeat_body(std::string_view b) { return parse_pod<Heartbeat>(b, "heartbeat"); }
Ack parse_ack_body(std::string_view b) { return parse_pod<Ack>(b, "ack"); }

SnapshotArrays arrays_of(const Snapshot& s) {
  return {s.id, s.x, s.y, s.z, s.vx, s.vy, s.vz, s.radius};
}

MessageView snapshot_message(std::string run_id, const SnapshotHeader& h, const SnapshotArrays& a,
                             std::string& body) {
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

Snapshot to_snapshot(const MessageView& m) {
  if (m.kind != Kind::snapshot) throw std::invalid_argument("to_snapshot: a " + std::string(kind_name(m.kind)) + " message");
  Snapshot s;
  s.run_id = m.run_id;
  s.seq = m.seq;
  s.header = parse_snapshot_body(m.body);
  const std::uint64_t n = s.header.count;
  const ArrayView* id = m.array("id");
  if (!id) throw std::invalid_argument("snapshot: array id missing");
  if (id->dtype != DType::i64 || id->width != 1 || id->count != n)
    throw std::invalid_argument("snapshot: array id must be " + std::to_string(n) + " x i64");
  s.id.resize(n);
  if (n) std::memcpy(s.id.data(), id->data, n * sizeof(std::int64_t));
  s.x = real_array(m, "x", n, true);
  s.y = real_array(m, "y", n, true);
  s.z = real_array(m, "z", n, true);
  s.vx = real_array(m, "vx", n, true);
  s.vy = real_array(m, "vy", n, true);
  s.vz = real_array(m, "vz", n, true);
  s.radius = real_array(m, "radius", n, false);
  return s;
}

SnapshotRef view_snapshot(const MessageView& m) {
  if (m.kind != Kind::snapshot) throw std::invalid_argument("view_snapshot: a " + std::string(kind_name(m.kind)) + " message");
  SnapshotRef r;
  r.header = parse_snapshot_body(m.body);
  const std::uint64_t n = r.header.count;
  auto direct = [&](const char* name, bool required, std::span<const double>& out) {
    const ArrayView* a = m.array(name);
    if (!a) {
      if (required) throw std::invalid_argument(std::string("snapshot: array ") + name + " missing");
      return true;
    }
    if (a->width != 1 || a->count != n)
      throw std::invalid_argument(std::string("snapshot: array ") + name + " has " + std::to_string(a->count) + " x " +
                                  std::to_string(a->width) + " elements, the header says " + std::to_string(n));
    if (a->dtype != DType::f64 || reinterpret_cast<std::uintptr_t>(a->data) % alignof(double) != 0) return false;
    out = a->as<double>();
    return true;
  };
  const ArrayView* id = m.array("id");
  if (!id) throw std::invalid_argument("snapshot: array id missing");
  if (id->dtype != DType::i64 || id->width != 1 || id->count != n)
    throw std::invalid_argument("snapshot: array id must be " + std::to_string(n) + " x i64");
  bool ok = reinterpret_cast<std::uintptr_t>(id->data) % alignof(std::int64_t) == 0;
  if (ok) r.arrays.id = id->as<std::int64_t>();
  ok = direct("x", true, r.arrays.x) && ok;
  ok = direct("y", true, r.arrays.y) && ok;
  ok = direct("z", true, r.arrays.z) && ok;
  ok = direct("vx", true, r.arrays.vx) && ok;
  ok = direct("vy", true, r.arrays.vy) && ok;
  ok = direct("vz", true, r.arrays.vz) && ok;
  ok = direct("radius", false, r.arrays.radius) && ok;
  if (!ok) {  // f32 or unaligned: convert
    r.owned = to_snapshot(m);
    r.arrays = arrays_of(r.owned);
  }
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
