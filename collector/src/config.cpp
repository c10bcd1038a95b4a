#include "siloflow/collector/config.hpp"

#include <toml++/toml.h>

#include <functional>
#include <limits>
#include <type_traits>
#include <sstream>
#include <stdexcept>

namespace siloflow::collector {
namespace {

[[noreturn]] void fail(const std::string& m) { throw std::invalid_argument(m); }

double as_float(const toml::node& n, const std::string& k) {
  if (auto v = n.as_floating_point()) return v->get();
  if (auto v = n.as_integer()) return static_cast<double>(v->get());
  fail(k + ": expected a number");
}
std::int64_t as_int(const toml::node& n, const std::string& k) {
  if (auto v = n.as_integer()) return v->get();
  fail(k + ": expected an integer");
}
std::string as_string(const toml::node& n, const std::string& k) {
  if (auto v = n.as_string()) return v->get();
  fail(k + ": expected a string");
}
std::string show(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}
std::string quote(const std::string& s) { return "\"" + s + "\""; }

struct Row {
  CollectorKey key;
  std::function<void(CollectorSpec&, const toml::node&, const std::string&)> set;
};

template <class T> std::string show_value(const T& v) {
  if constexpr (std::is_same_v<T, std::string>) return quote(v);
  else if constexpr (std::is_floating_point_v<T>) return show(v);
  else return std::to_string(v);
}

// One row: `get` returns a reference to the field; reading and showing follow its type.
template <class Get> Row row(const char* name, const char* unit, const char* doc, Get get) {
  using T = std::remove_cvref_t<decltype(get(std::declval<CollectorSpec&>()))>;
  const char* type = std::is_same_v<T, std::string> ? "string" : (std::is_floating_point_v<T> ? "float" : "integer");
  Row r;
  r.key = {name, type, unit, doc, [get](const CollectorSpec& s) { return show_value(get(const_cast<CollectorSpec&>(s))); }};
  r.set = [get](CollectorSpec& s, const toml::node& n, const std::string& k) {
    if constexpr (std::is_same_v<T, std::string>) get(s) = as_string(n, k);
    else if constexpr (std::is_floating_point_v<T>) get(s) = as_float(n, k);
    else {
      const std::int64_t v = as_int(n, k);
      if (v < std::numeric_limits<T>::min() || v > std::numeric_limits<T>::max())
        fail(k + " = " + std::to_string(v) + ": out of range");
      get(s) = static_cast<T>(v);
    }
  };
  return r;
}

const std::vector<Row>& rows() {
  static const std::vector<Row> r{
      row("collect.listen", "-", "ingest endpoint the sims connect to (lossless, acknowledged)", [](CollectorSpec& s) -> auto& { return s.listen; }),
      row("collect.fields", "-", "field updates are published here (PUB)", [](CollectorSpec& s) -> auto& { return s.fields; }),
      row("collect.requests", "-", "analyzers ask for the current fields here (late joiners), and send controls", [](CollectorSpec& s) -> auto& { return s.requests; }),
      row("collect.recording", "-", "HDF5 recording (appended to if it exists); empty = do not record", [](CollectorSpec& s) -> auto& { return s.recording; }),
      row("collect.compression", "-", "deflate level 0-9 of the recorded grain arrays (0: none, fastest)", [](CollectorSpec& s) -> auto& { return s.compression; }),
      row("collect.curve_key", "-", "CURVE key file (siloflow keygen) to bind beyond this machine", [](CollectorSpec& s) -> auto& { return s.curve_key; }),
      row("collect.curve_clients", "-", "directory of allowed client public keys (*.pub); empty = any client holding the server key", [](CollectorSpec& s) -> auto& { return s.curve_clients; }),
      row("collect.batch", "-", "messages taken between flushes of the recording and acknowledgements", [](CollectorSpec& s) -> auto& { return s.batch; }),
      row("collect.exit_after_runs", "-", "exit once this many runs have ended; 0 = run until stopped", [](CollectorSpec& s) -> auto& { return s.exit_after_runs; }),
      row("collect.exit_when_idle", "s", "exit when no message came for this long; 0 = never", [](CollectorSpec& s) -> auto& { return s.exit_when_idle; }),
      row("collect.status_seconds", "s", "wall-clock seconds between status lines; 0 = none", [](CollectorSpec& s) -> auto& { return s.status_seconds; }),
      row("binning.spacing_d", "d", "distance between bin centres in r and z", [](CollectorSpec& s) -> auto& { return s.binning.spacing_d; }),
      row("binning.r_window_d", "d", "full width of a bin in r (paper: 1)", [](CollectorSpec& s) -> auto& { return s.binning.r_window_d; }),
      row("binning.z_window_d", "d", "full height of a bin in z; 0 = paper: 1 (3D), 1.5 (2D)", [](CollectorSpec& s) -> auto& { return s.binning.z_window_d; }),
      row("binning.r_max_d", "d", "last r centre; 0 = the silo radius H", [](CollectorSpec& s) -> auto& { return s.binning.r_max_d; }),
      row("binning.z_min_d", "d", "first z centre (z = 0: the aperture plane)", [](CollectorSpec& s) -> auto& { return s.binning.z_min_d; }),
      row("binning.z_max_d", "d", "last z centre; 0 = max(4 R, 10 d)", [](CollectorSpec& s) -> auto& { return s.binning.z_max_d; }),
      row("binning.kernel", "-", "box (the paper's bins), lucy or gaussian (smooth coarse-graining)", [](CollectorSpec& s) -> auto& { return s.binning.kernel; }),
      row("binning.kernel_width_d", "d", "lucy: support radius; gaussian: sigma (cut at 3 sigma)", [](CollectorSpec& s) -> auto& { return s.binning.kernel_width_d; }),
      row("binning.batches", "-", "batch means keep between this many and twice as many batches", [](CollectorSpec& s) -> auto& { return s.binning.batches; }),
      row("binning.transient_time", "s", "time after opening left out; < 0 = detected from the flow rate", [](CollectorSpec& s) -> auto& { return s.binning.transient_time; }),
      row("binning.transient_window", "-", "snapshots per window of the automatic transient detection", [](CollectorSpec& s) -> auto& { return s.binning.transient_window; }),
      row("binning.field_every", "-", "publish and record a run's fields every this many of its snapshots", [](CollectorSpec& s) -> auto& { return s.binning.field_every; }),
  };
  return r;
}

void apply_node(CollectorSpec& spec, const std::string& key, const toml::node& n) {
  for (const auto& row : rows())
    if (row.key.name == key) return row.set(spec, n, key);
  std::string known;
  for (const auto& row : rows()) known += (known.empty() ? "" : ", ") + row.key.name;
  fail(key + ": unknown key (known: " + known + ")");
}

}  // namespace

const std::vector<CollectorKey>& collector_keys() {
  static const std::vector<CollectorKey> k = [] {
    std::vector<CollectorKey> v;
    for (const auto& r : rows()) v.push_back(r.key);
    return v;
  }();
  return k;
}

void apply_toml(CollectorSpec& spec, std::string_view text, std::string_view origin) {
  toml::table t;
  try {
    t = toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    std::ostringstream o;
    o << origin << ":" << e.source().begin.line << ": " << e.description();
    fail(o.str());
  }
  for (const auto& [section, node] : t) {
    const auto* tab = node.as_table();
    if (!tab) fail(std::string(origin) + ": " + std::string(section.str()) + ": expected a [section]");
    for (const auto& [k, v] : *tab) apply_node(spec, std::string(section.str()) + "." + std::string(k.str()), v);
  }
}

void apply_override(CollectorSpec& spec, std::string_view a) {
  const auto eq = a.find('=');
  if (eq == std::string_view::npos) fail("--set " + std::string(a) + ": expected key=value");
  std::string key(a.substr(0, eq)), value(a.substr(eq + 1));
  toml::table t;
  try {
    t = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    t = toml::table{{"v", value}};  // a bare word is a string
  }
  apply_node(spec, key, *t.get("v"));
}

}  // namespace siloflow::collector
