#pragma once
// A table of configuration keys for a spec struct: one row per key (dotted name,
// type, unit, meaning, and how to show and set its field), from which TOML files,
// `--set key=value` overrides, `--list-keys` listings and resolved-spec TOML are
// all served, for every stage (sim, collector, analyzer, study).
// Unknown keys and wrong types throw std::invalid_argument naming the key; a TOML
// syntax error names the file and line. Values are shown as TOML writes them
// (floats in the shortest form that reads back exactly, strings quoted and escaped).
#include <toml++/toml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace siloflow::common {

template <class Spec> struct ConfigKey {
  std::string name, type, unit, doc;             // type: float, integer, bool, string, floats, strings
  std::function<std::string(const Spec&)> show;  // value as TOML
  std::function<void(Spec&, const toml::node&, const std::string&)> set;  // throws naming the key
};

namespace key_detail {
[[noreturn]] inline void fail(const std::string& m) { throw std::invalid_argument(m); }
// Every float key takes finite numbers only: TOML's inf and nan are refused here,
// naming the key, so no range check below ("> 0") can let an infinity through
// (overflowing literals such as 1e999 the TOML parser refuses itself).
inline double as_float(const toml::node& n, const std::string& k) {
  double x = 0.0;
  if (auto v = n.as_floating_point())
    x = v->get();
  else if (auto v = n.as_integer())
    x = static_cast<double>(v->get());
  else
    fail(k + ": expected a number");
  if (!std::isfinite(x)) {
    const std::string what = std::isnan(x) ? "nan" : (x > 0 ? "inf" : "-inf");
    fail(k + " = " + what + ": must be a finite number");
  }
  return x;
}
inline std::int64_t as_int(const toml::node& n, const std::string& k) {
  if (auto v = n.as_integer()) return v->get();
  fail(k + ": expected an integer");
}
inline std::string as_string(const toml::node& n, const std::string& k) {
  if (auto v = n.as_string()) return v->get();
  fail(k + ": expected a string");
}
inline bool as_bool(const toml::node& n, const std::string& k) {
  if (auto v = n.as_boolean()) return v->get();
  fail(k + ": expected true or false");
}
template <class T> struct is_vector : std::false_type {};
template <class T> struct is_vector<std::vector<T>> : std::true_type {};
}  // namespace key_detail

// A value as TOML writes it.
inline std::string show_value(double v) {
  char buf[32];
  const auto end = std::to_chars(buf, buf + sizeof buf, v).ptr;  // shortest form that reads back exactly
  std::string s(buf, end);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // a float, also when whole
  return s;
}
inline std::string show_value(bool v) { return v ? "true" : "false"; }
inline std::string show_value(const std::string& v) {  // quotes, backslashes escaped
  std::ostringstream o;
  o << toml::toml_formatter(toml::value<std::string>(v), toml::format_flags::none);
  return o.str();
}
template <class I>
requires std::is_integral_v<I> std::string show_value(I v) { return std::to_string(v); }
template <class T> std::string show_value(const std::vector<T>& v) {
  std::string o = "[";
  for (std::size_t i = 0; i < v.size(); ++i) o += (i ? ", " : "") + show_value(v[i]);
  return o + "]";
}

// One row: `get` returns a reference to the field; reading and showing follow its type.
template <class Spec, class Get>
ConfigKey<Spec> config_key(const char* name, const char* unit, const char* doc, Get get) {
  using namespace key_detail;
  using T = std::remove_cvref_t<decltype(get(std::declval<Spec&>()))>;
  const char* type = std::is_same_v<T, std::vector<double>>        ? "floats"
                     : std::is_same_v<T, std::vector<std::string>> ? "strings"
                     : std::is_same_v<T, std::string>              ? "string"
                     : std::is_same_v<T, bool>                     ? "bool"
                     : std::is_floating_point_v<T>                 ? "float"
                                                                   : "integer";
  ConfigKey<Spec> r{name, type, unit, doc, {}, {}};
  r.show = [get](const Spec& s) { return show_value(get(const_cast<Spec&>(s))); };
  r.set = [get](Spec& s, const toml::node& n, const std::string& k) {
    if constexpr (is_vector<T>::value) {
      const auto* arr = n.as_array();
      if (!arr) fail(k + ": expected an array [...]");
      T out;
      for (const auto& e : *arr) {
        if constexpr (std::is_same_v<T, std::vector<double>>)
          out.push_back(as_float(e, k));
        else
          out.push_back(as_string(e, k));
      }
      get(s) = std::move(out);
    } else if constexpr (std::is_same_v<T, std::string>)
      get(s) = as_string(n, k);
    else if constexpr (std::is_same_v<T, bool>)
      get(s) = as_bool(n, k);
    else if constexpr (std::is_floating_point_v<T>)
      get(s) = as_float(n, k);
    else {
      const std::int64_t v = as_int(n, k);
      if (!std::in_range<T>(v)) fail(k + " = " + std::to_string(v) + ": out of range");
      get(s) = static_cast<T>(v);
    }
  };
  return r;
}

// The rows of a part's table as rows of a whole that holds the part at `member`
// (the [binning] keys of the collector's spec and of `siloflow analyze`'s options).
template <class Whole, class Part>
std::vector<ConfigKey<Whole>> lift_keys(const std::vector<ConfigKey<Part>>& keys, Part Whole::*member) {
  std::vector<ConfigKey<Whole>> out;
  out.reserve(keys.size());
  for (const auto& k : keys)
    out.push_back(
        {k.name, k.type, k.unit, k.doc, [show = k.show, member](const Whole& w) { return show(w.*member); },
         [set = k.set, member](Whole& w, const toml::node& n, const std::string& key) { set(w.*member, n, key); }});
  return out;
}

// The row named `key`. Unknown: "KEY: unknown key (`LISTER` lists them)", or with no
// lister "KEY: unknown key (known: a, b, ...)".
template <class Spec>
const ConfigKey<Spec>& find_key(const std::vector<ConfigKey<Spec>>& keys, const std::string& key,
                                std::string_view lister = {}) {
  for (const auto& k : keys)
    if (k.name == key) return k;
  if (!lister.empty()) key_detail::fail(key + ": unknown key (`" + std::string(lister) + "` lists them)");
  std::string known;
  for (const auto& k : keys) known += (known.empty() ? "" : ", ") + k.name;
  key_detail::fail(key + ": unknown key (known: " + known + ")");
}

template <class Spec>
void apply_key(const std::vector<ConfigKey<Spec>>& keys, Spec& spec, const std::string& key, const toml::node& n,
               std::string_view lister = {}) {
  find_key(keys, key, lister).set(spec, n, key);
}

// A parsed TOML document; a syntax error throws "ORIGIN:LINE: what".
inline toml::table parse_toml(std::string_view text, std::string_view origin) {
  try {
    return toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    std::ostringstream o;
    o << origin << ":" << e.source().begin.line << ": " << e.description();
    key_detail::fail(o.str());
  }
}

// Every value of a document of [section] tables (nested tables give dotted names:
// [material.wall] youngs_modulus is material.wall.youngs_modulus). A section no key lies
// in is refused even when empty (a misspelt [partciles] used to pass unnoticed).
template <class Spec>
void apply_table(const std::vector<ConfigKey<Spec>>& keys, Spec& spec, const toml::table& t, std::string_view origin,
                 std::string_view lister = {}, const std::string& prefix = {}) {
  for (const auto& [k, node] : t) {
    const std::string name = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const auto* sub = node.as_table()) {
      const bool known = std::any_of(keys.begin(), keys.end(), [&](const ConfigKey<Spec>& c) {
        return c.name.size() > name.size() && c.name.compare(0, name.size(), name) == 0 && c.name[name.size()] == '.';
      });
      if (!known) {
        std::string sections;
        for (const auto& c : keys) {
          const std::string sec = c.name.substr(0, c.name.find('.'));
          if (sections.find("[" + sec + "]") == std::string::npos)
            sections += (sections.empty() ? "" : ", ") + ("[" + sec + "]");
        }
        key_detail::fail(std::string(origin) + ": [" + name + "]: unknown section (known: " + sections + ")");
      }
      apply_table(keys, spec, *sub, origin, lister, name);
    } else if (prefix.empty())
      key_detail::fail(std::string(origin) + ": " + name + ": expected a [section]");
    else
      apply_key(keys, spec, name, node, lister);
  }
}

template <class Spec>
void apply_toml(const std::vector<ConfigKey<Spec>>& keys, Spec& spec, std::string_view text, std::string_view origin,
                std::string_view lister = {}) {
  apply_table(keys, spec, parse_toml(text, origin), origin, lister);
}

// "key=value", the value in TOML syntax; for a string key any value is the string
// itself unless quoted (--set io.out=run1, --set 'io.out="a b"').
template <class Spec>
void apply_override(const std::vector<ConfigKey<Spec>>& keys, Spec& spec, std::string_view a,
                    std::string_view lister = {}) {
  const auto eq = a.find('=');
  if (eq == std::string_view::npos || eq == 0) key_detail::fail("--set " + std::string(a) + ": expected key=value");
  std::string key(a.substr(0, eq)), value(a.substr(eq + 1));
  while (!key.empty() && key.back() == ' ') key.pop_back();
  const auto& k = find_key(keys, key, lister);
  toml::table t;
  try {
    t = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    if (k.type != "string") key_detail::fail(key + " = " + value + ": expected a " + k.type);
    t = toml::table{{"v", value}};
  }
  if (k.type == "string" && !t["v"].is_string()) t = toml::table{{"v", value}};
  k.set(spec, *t.get("v"), key);
}

// The spec as a TOML document, one [section] per first name part, in table order.
template <class Spec> std::string to_toml(const std::vector<ConfigKey<Spec>>& keys, const Spec& spec) {
  std::string out, section;
  for (const auto& k : keys) {
    const auto dot = k.name.find('.');
    const std::string sec = k.name.substr(0, dot);
    if (sec != section) {
      out += (out.empty() ? "[" : "\n[") + sec + "]\n";
      section = sec;
    }
    out += k.name.substr(dot + 1) + " = " + k.show(spec) + "\n";
  }
  return out;
}

}  // namespace siloflow::common
