#pragma once
// A table of configuration keys for a spec struct: one row per key (name,
// type, unit, meaning, and a getter for the field), from which TOML files,
// `--set key=value` overrides and `--list-keys` listings are all served.
// Unknown keys and wrong types throw std::invalid_argument naming the key;
// a TOML syntax error names the file and line.
#include <toml++/toml.h>

#include <cstdint>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace siloflow::collector {

template <class Spec>
struct ConfigKey {
  std::string name, type, unit, doc;
  std::function<std::string(const Spec&)> show;                                  // value as TOML
  std::function<void(Spec&, const toml::node&, const std::string&)> set;       // throws naming the key
};

namespace key_detail {
[[noreturn]] inline void fail(const std::string& m) { throw std::invalid_argument(m); }
inline double as_float(const toml::node& n, const std::string& k) {
  if (auto v = n.as_floating_point()) return v->get();
  if (auto v = n.as_integer()) return static_cast<double>(v->get());
  fail(k + ": expected a number");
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
template <class T> std::string show_value(const T& v) {
  if constexpr (is_vector<T>::value) {
    std::string o = "[";
    for (std::size_t i = 0; i < v.size(); ++i) o += (i ? ", " : "") + show_value(v[i]);
    return o + "]";
  } else if constexpr (std::is_same_v<T, std::string>) {  // as TOML writes it: quotes, backslashes escaped
    std::ostringstream o;
    o << toml::toml_formatter(toml::value<std::string>(v), toml::format_flags::none);
    return o.str();
  }
  else if constexpr (std::is_same_v<T, bool>) return v ? "true" : "false";
  else if constexpr (std::is_floating_point_v<T>) {
    std::ostringstream o;
    o << v;
    return o.str();
  } else return std::to_string(v);
}
}  // namespace key_detail

// One row: `get` returns a reference to the field; reading and showing follow its type.
template <class Spec, class Get>
ConfigKey<Spec> config_key(const char* name, const char* unit, const char* doc, Get get) {
  using namespace key_detail;
  using T = std::remove_cvref_t<decltype(get(std::declval<Spec&>()))>;
  const char* type = std::is_same_v<T, std::vector<double>>        ? "floats"
                     : std::is_same_v<T, std::vector<std::string>> ? "strings"
                     : std::is_same_v<T, std::string>              ? "string"
                     : std::is_same_v<T, bool>      ? "bool"
                     : std::is_floating_point_v<T>  ? "float"
                                                    : "integer";
  ConfigKey<Spec> r{name, type, unit, doc, {}, {}};
  r.show = [get](const Spec& s) { return show_value(get(const_cast<Spec&>(s))); };
  r.set = [get](Spec& s, const toml::node& n, const std::string& k) {
    if constexpr (is_vector<T>::value) {
      const auto* arr = n.as_array();
      if (!arr) fail(k + ": expected an array [...]");
      T out;
      for (const auto& e : *arr) {
        if constexpr (std::is_same_v<T, std::vector<double>>) out.push_back(as_float(e, k));
        else out.push_back(as_string(e, k));
      }
      get(s) = std::move(out);
    } else if constexpr (std::is_same_v<T, std::string>) get(s) = as_string(n, k);
    else if constexpr (std::is_same_v<T, bool>) get(s) = as_bool(n, k);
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

template <class Spec>
void apply_key(const std::vector<ConfigKey<Spec>>& keys, Spec& spec, const std::string& key, const toml::node& n) {
  for (const auto& k : keys)
    if (k.name == key) return k.set(spec, n, key);
  std::string known;
  for (const auto& k : keys) known += (known.empty() ? "" : ", ") + k.name;
  key_detail::fail(key + ": unknown key (known: " + known + ")");
}

// A TOML document of [section] tables; `origin` names it in errors.
template <class Spec>
void apply_toml(const std::vector<ConfigKey<Spec>>& keys, Spec& spec, std::string_view text, std::string_view origin) {
  toml::table t;
  try {
    t = toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    std::ostringstream o;
    o << origin << ":" << e.source().begin.line << ": " << e.description();
    key_detail::fail(o.str());
  }
  for (const auto& [section, node] : t) {
    const auto* tab = node.as_table();
    if (!tab) key_detail::fail(std::string(origin) + ": " + std::string(section.str()) + ": expected a [section]");
    for (const auto& [k, v] : *tab) apply_key(keys, spec, std::string(section.str()) + "." + std::string(k.str()), v);
  }
}

// "key=value", the value in TOML syntax (a bare word is a string).
template <class Spec>
void apply_override(const std::vector<ConfigKey<Spec>>& keys, Spec& spec, std::string_view a) {
  const auto eq = a.find('=');
  if (eq == std::string_view::npos) key_detail::fail("--set " + std::string(a) + ": expected key=value");
  std::string key(a.substr(0, eq)), value(a.substr(eq + 1));
  toml::table t;
  try {
    t = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    t = toml::table{{"v", value}};
  }
  apply_key(keys, spec, key, *t.get("v"));
}

}  // namespace siloflow::collector
