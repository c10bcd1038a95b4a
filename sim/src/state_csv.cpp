// CSV state files: the layout in state_io.hpp.
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <numeric>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "state_detail.hpp"

namespace siloflow::sim::io::detail {
namespace {

std::string_view trim(std::string_view s) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  for (;;) {
    const auto comma = line.find(',');
    fields.push_back(trim(line.substr(0, comma)));
    if (comma == std::string_view::npos) return fields;
    line.remove_prefix(comma + 1);
  }
}

bool parse_number(std::string_view s, double& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return !s.empty() && ec == std::errc() && end == s.data() + s.size();
}

bool parse_integer(std::string_view s, std::int64_t& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return !s.empty() && ec == std::errc() && end == s.data() + s.size();
}

// Where each field of a line goes: 0..9 the columns of kColumns, kIdField the id.
constexpr int kIdField = static_cast<int>(kColumns.size());

std::vector<int> header_layout(const std::vector<std::string_view>& names, const std::string& where) {
  std::vector<int> layout;
  for (const auto name : names) {
    int field = -1;
    if (name == "id") field = kIdField;
    for (std::size_t k = 0; k < kColumns.size(); ++k)
      if (name == kColumns[k]) field = static_cast<int>(k);
    if (field < 0)
      throw std::runtime_error(where + ": unknown column \"" + std::string(name) +
                               "\" in the header (known: id, x, y, z, vx, vy, vz, wx, wy, wz, d)");
    if (std::find(layout.begin(), layout.end(), field) != layout.end())
      throw std::runtime_error(where + ": column \"" + std::string(name) + "\" appears twice in the header");
    layout.push_back(field);
  }
  for (std::size_t k = 0; k < kColumns.size(); ++k)
    if (std::find(layout.begin(), layout.end(), static_cast<int>(k)) == layout.end())
      throw std::runtime_error(where + ": missing required column \"" + std::string(kColumns[k]) + "\" in the header");
  return layout;
}

// A header names columns; a row of numbers starts with a digit, a sign or a point.
bool is_header(const std::vector<std::string_view>& fields) {
  double ignored;
  return !fields[0].empty() && std::isalpha(static_cast<unsigned char>(fields[0][0])) &&
         !parse_number(fields[0], ignored);
}

}  // namespace

Particles read_csv(const std::string& path, double density) {
  std::ifstream in(path);
  if (!in)
    throw std::runtime_error(path + (std::filesystem::exists(path) ? ": cannot open the file" : ": no such file"));
  Particles p;
  std::vector<int> layout;  // empty until the first non-comment line
  bool has_id = false;
  std::string text;
  for (std::int64_t line_no = 1; std::getline(in, text); ++line_no) {
    std::string_view line = text;
    if (line_no == 1 && line.starts_with("\xEF\xBB\xBF")) line.remove_prefix(3);  // UTF-8 byte order mark
    line = trim(line);
    if (line.empty() || line.front() == '#') continue;
    const std::string where = path + ":" + std::to_string(line_no);
    const auto fields = split_fields(line);
    if (layout.empty()) {
      if (is_header(fields)) {
        layout = header_layout(fields, where);
        has_id = std::find(layout.begin(), layout.end(), kIdField) != layout.end();
        continue;
      }
      layout.resize(kColumns.size());
      std::iota(layout.begin(), layout.end(), 0);
    }
    if (fields.size() != layout.size())
      throw std::runtime_error(where + ": wrong column count: " + std::to_string(fields.size()) + ", expected " +
                               std::to_string(layout.size()));
    Row v{};
    std::int64_t id = static_cast<std::int64_t>(p.size());
    for (std::size_t f = 0; f < fields.size(); ++f) {
      const int field = layout[f];
      const bool ok = field == kIdField ? parse_integer(fields[f], id) : parse_number(fields[f], v[field]);
      if (!ok)
        throw std::runtime_error(where + ": unparsable " + (field == kIdField ? "integer" : "number") + " \"" +
                                 std::string(fields[f]) + "\" in column " +
                                 (field == kIdField ? "id" : kColumns[field]));
    }
    if (const auto problem = row_problem(v); !problem.empty()) throw std::runtime_error(where + ": " + problem);
    add_row(p, id, v, density);
  }
  if (in.bad()) throw std::runtime_error(path + ": read error");
  if (has_id) check_unique_ids(path, p);
  return p;
}

void write_csv(const std::string& path, const Particles& p) {
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "w"), &std::fclose);
  if (!f) throw std::runtime_error(path + ": cannot open for writing: " + std::strerror(errno));
  std::fputs("id,x,y,z,vx,vy,vz,wx,wy,wz,d\n", f.get());
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Row v = row_of(p, i);
    std::fprintf(f.get(), "%lld", static_cast<long long>(p.id[i]));
    for (const double value : v) std::fprintf(f.get(), ",%.17g", value);
    std::fputc('\n', f.get());
  }
  if (std::fflush(f.get()) != 0 || std::ferror(f.get()))
    throw std::runtime_error(path + ": write error: " + std::strerror(errno));
}

}  // namespace siloflow::sim::io::detail
