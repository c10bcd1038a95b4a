#include "siloflow/collector/dump_import.hpp"

#include <sys/stat.h>
#include <zlib.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace siloflow::collector {
namespace {

// A file read to its end through zlib, which reads gzip and plain files alike. Only a
// regular file: /dev/zero was read for ever (its lines of NUL bytes looked empty), and a
// named pipe with no writer blocked the open for ever, both deaf to Ctrl-C (a pipe is
// followed with --follow, dump_follow.hpp). A line holds whatever bytes it has, NUL among
// them (gzgets' C strings made a line starting with NUL blank, skipped), at most kMaxDumpLine.
class GzLines final : public LineSource {
 public:
  explicit GzLines(const std::string& path) : f_(nullptr) {
    if (const std::string why = not_a_dump_file(path); !why.empty()) throw std::runtime_error(why);
    f_ = gzopen(path.c_str(), "rb");
    if (!f_) throw std::runtime_error(path + ": cannot open the dump file");
    gzbuffer(f_, 1 << 17);
  }
  ~GzLines() override {
    if (f_) gzclose(f_);
  }
  GzLines(const GzLines&) = delete;
  GzLines& operator=(const GzLines&) = delete;
  bool line(std::string& out) override {
    out.clear();
    for (;;) {
      if (pos_ == end_) {
        const int n = gzread(f_, buf_, sizeof buf_);
        if (n <= 0) {
          int err = Z_OK;
          const char* what = gzerror(f_, &err);
          if (n < 0 || (err != Z_OK && err != Z_STREAM_END))
            throw std::runtime_error(std::string("cannot read (") + what + "; a gzip file cut off?)");
          return !out.empty();  // a last line without its newline counts
        }
        pos_ = 0;
        end_ = static_cast<std::size_t>(n);
      }
      const char* b = buf_ + pos_;
      const auto* nl = static_cast<const char*>(std::memchr(b, '\n', end_ - pos_));
      const std::size_t take = nl ? static_cast<std::size_t>(nl - b) : end_ - pos_;
      if (out.size() + take > kMaxDumpLine) throw std::runtime_error(kLineTooLong);
      out.append(b, take);
      pos_ += take;
      if (nl) {
        ++pos_;
        return true;
      }
    }
  }

 private:
  gzFile f_;
  char buf_[1 << 16];
  std::size_t pos_ = 0, end_ = 0;
};

std::vector<std::string_view> words(std::string_view s) {
  std::vector<std::string_view> w;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r')) ++i;
    const std::size_t b = i;
    while (i < s.size() && s[i] != ' ' && s[i] != '\t' && s[i] != '\r') ++i;
    if (i > b) w.push_back(s.substr(b, i - b));
  }
  return w;
}

bool parse_double(std::string_view w, double& v) {
  const auto r = std::from_chars(w.data(), w.data() + w.size(), v);
  return r.ec == std::errc() && r.ptr == w.data() + w.size() && std::isfinite(v);
}
// Dump text for an error message, in quotes: bytes that are not printable ASCII as \xNN
// (a binary file given as a dump must not reach the terminal raw), cut after 60 characters.
std::string echoed(std::string_view text) {
  constexpr std::size_t kShown = 60;
  std::string q = "'";
  for (std::size_t i = 0; i < text.size() && i < kShown; ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7f) {
      q += static_cast<char>(c);
    } else {
      static constexpr char digits[] = "0123456789abcdef";
      q += "\\x";
      q += digits[c >> 4];
      q += digits[c & 15];
    }
  }
  q += "'";
  if (text.size() > kShown)
    q += " (cut at " + std::to_string(kShown) + " of " + std::to_string(text.size()) + " bytes)";
  return q;
}

bool parse_int(std::string_view w, std::int64_t& v) {
  const auto r = std::from_chars(w.data(), w.data() + w.size(), v);
  return r.ec == std::errc() && r.ptr == w.data() + w.size();
}

}  // namespace

std::string not_a_dump_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return "";
  if (S_ISDIR(st.st_mode)) return path + ": a directory, not a dump file";
  if (!S_ISREG(st.st_mode))
    return path + ": not a regular file (a device, pipe or socket); a named pipe needs --follow";
  return "";
}

DumpReader::DumpReader(std::string path) : path_(std::move(path)), lines_(std::make_unique<GzLines>(path_)) {}

DumpReader::DumpReader(std::string path, std::unique_ptr<LineSource> lines)
    : path_(std::move(path)), lines_(std::move(lines)) {}

DumpReader::~DumpReader() = default;

void DumpReader::fail(const std::string& what) const {
  throw std::runtime_error(path_ + ":" + std::to_string(line_no_) + ": " + what);
}

bool DumpReader::line(std::string& out) {
  // Ctrl-C: a look every 4096 lines (a long dump, read at ~1e7 lines/s, stops within a moment)
  if (stop_ && (line_no_ & 4095) == 0 && stop_->load())
    throw DumpInterrupted("interrupted at " + path_ + ":" + std::to_string(line_no_));
  try {
    if (!lines_->line(out)) return false;
  } catch (const std::runtime_error& e) {
    ++line_no_;  // the line that could not be read
    fail(e.what());
  }
  ++line_no_;
  return true;
}

// Long (~90 lines) on purpose: the dump format's sections in file order (ITEM: TIMESTEP, NUMBER
// OF ATOMS, BOX BOUNDS, ATOMS), each checked where it is read so the error names its line.
bool DumpReader::next(DumpFrame& f) {
  std::string l;
  // skip blank lines between frames; the end of the file ends the dump
  do {
    if (!line(l)) return false;
  } while (words(l).empty());
  auto expect_item = [&](std::string_view item) {
    if (l.rfind("ITEM: " + std::string(item), 0) != 0)
      fail("expected 'ITEM: " + std::string(item) + "', found " + echoed(l));
  };
  auto need_line = [&](const char* what) {
    if (!line(l)) fail(std::string("the file ends inside a frame (expected ") + what + ")");
  };
  expect_item("TIMESTEP");
  f.where = path_ + ":" + std::to_string(line_no_);
  need_line("the timestep");
  {
    const auto w = words(l);
    if (w.size() != 1 || !parse_int(w[0], f.timestep)) fail("timestep " + echoed(l) + " is not an integer");
  }
  need_line("ITEM: NUMBER OF ATOMS");
  expect_item("NUMBER OF ATOMS");
  need_line("the number of atoms");
  std::int64_t n = 0;
  {
    const auto w = words(l);
    if (w.size() != 1 || !parse_int(w[0], n) || n < 0) fail("number of atoms " + echoed(l) + " is not a count");
    if (n > 1'000'000'000) fail("number of atoms " + std::to_string(n) + " is beyond what siloflow reads (1e9)");
    if (n == 0) fail("a frame of 0 atoms (timestep " + std::to_string(f.timestep) + "): nothing to average; remove it");
  }
  need_line("ITEM: BOX BOUNDS");
  expect_item("BOX BOUNDS");
  for (int k = 0; k < 3; ++k) need_line("a box bound line");
  need_line("ITEM: ATOMS");
  expect_item("ATOMS");
  const auto cols = words(l);
  int c_id = -1, c_x = -1, c_y = -1, c_z = -1, c_vx = -1, c_vy = -1, c_vz = -1, c_r = -1, c_d = -1, c_m = -1;
  for (std::size_t k = 2; k < cols.size(); ++k) {
    const int c = static_cast<int>(k) - 2;
    const auto n_ = cols[k];
    if (n_ == "id")
      c_id = c;
    else if (n_ == "x")
      c_x = c;
    else if (n_ == "y")
      c_y = c;
    else if (n_ == "z")
      c_z = c;
    else if (n_ == "vx")
      c_vx = c;
    else if (n_ == "vy")
      c_vy = c;
    else if (n_ == "vz")
      c_vz = c;
    else if (n_ == "radius")
      c_r = c;
    else if (n_ == "diameter")
      c_d = c;
    else if (n_ == "mass")
      c_m = c;
    else if (n_ == "xs" || n_ == "xu" || n_ == "xsu")
      fail("column " + echoed(n_) + ": only unscaled, wrapped coordinates x y z are read (dump custom ... x y z)");
  }
  std::string missing;
  for (auto [name, c] :
       {std::pair{"id", c_id}, {"x", c_x}, {"y", c_y}, {"z", c_z}, {"vx", c_vx}, {"vy", c_vy}, {"vz", c_vz}})
    if (c < 0) missing += (missing.empty() ? "" : " ") + std::string(name);
  if (!missing.empty()) fail("ITEM: ATOMS lacks the columns " + missing + " (needed: id x y z vx vy vz)");
  const std::size_t ncols = cols.size() - 2;
  f.id.resize(n);
  for (auto* v : {&f.x, &f.y, &f.z, &f.vx, &f.vy, &f.vz}) v->resize(n);
  f.radius.assign(c_r >= 0 || c_d >= 0 ? n : 0, 0.0);
  f.mass.assign(c_m >= 0 ? n : 0, 0.0);
  for (std::int64_t i = 0; i < n; ++i) {
    need_line("an atom line");
    const auto w = words(l);
    if (w.size() != ncols)
      fail("atom line has " + std::to_string(w.size()) + " values, ITEM: ATOMS names " + std::to_string(ncols));
    if (!parse_int(w[c_id], f.id[i])) fail("id " + echoed(w[c_id]) + " is not an integer");
    // a number within (lo, hi) (lo < v < hi; the bounds: kDumpBounds in dump_import.hpp)
    auto num = [&](int c, double& out, const char* name, double lo, double hi, const char* range) {
      if (!parse_double(w[c], out)) fail(std::string(name) + " " + echoed(w[c]) + " is not a finite number");
      if (!(out > lo && out < hi)) fail(std::string(name) + " " + echoed(w[c]) + ": must be " + range);
    };
    const double x_max = kDumpMaxPosition, v_max = kDumpMaxSpeed;
    num(c_x, f.x[i], "x", -x_max, x_max, "within 1e5 m");
    num(c_y, f.y[i], "y", -x_max, x_max, "within 1e5 m");
    num(c_z, f.z[i], "z", -x_max, x_max, "within 1e5 m");
    num(c_vx, f.vx[i], "vx", -v_max, v_max, "within 1e5 m/s");
    num(c_vy, f.vy[i], "vy", -v_max, v_max, "within 1e5 m/s");
    num(c_vz, f.vz[i], "vz", -v_max, v_max, "within 1e5 m/s");
    if (c_r >= 0) {
      num(c_r, f.radius[i], "radius", 0, kDumpMaxRadius, "in (0, 1) m");
    } else if (c_d >= 0) {
      num(c_d, f.radius[i], "diameter", 0, 2 * kDumpMaxRadius, "in (0, 2) m");
      f.radius[i] *= 0.5;
    }
    if (c_m >= 0) num(c_m, f.mass[i], "mass", 0, kDumpMaxMass, "in (0, 1e6) kg");
  }
  return true;
}

DumpConverter::DumpConverter(DumpImportOptions o) : o_(o) {
  if (o_.dim != 2 && o_.dim != 3) throw std::invalid_argument("--dim " + std::to_string(o_.dim) + ": must be 2 or 3");
  if (!(o_.d > 0 && o_.d < 1)) throw std::invalid_argument("--d: the grain diameter must be in (0, 1) m");
  if (!(o_.aperture_radius > 0 && std::isfinite(o_.aperture_radius)))
    throw std::invalid_argument("--R: the aperture radius must be > 0 and finite (metres)");
  if (!(o_.silo_radius > o_.aperture_radius && o_.silo_radius <= 1e5 * o_.d))
    throw std::invalid_argument(
        "--H: the silo radius must be larger than the aperture radius and at most 1e5 d (metres)");
  if (!(o_.density > 0 && std::isfinite(o_.density)))
    throw std::invalid_argument("--density: must be > 0 and finite (kg/m^3)");
  if (!(o_.gravity > 0 && std::isfinite(o_.gravity)))
    throw std::invalid_argument("--gravity: must be > 0 and finite (m/s^2)");
  if (!(o_.dt >= 0 && std::isfinite(o_.dt))) throw std::invalid_argument("--dt: must be >= 0 and finite (seconds)");
  for (const double c : o_.center)
    if (!(std::abs(c) < kDumpMaxPosition))
      throw std::invalid_argument("--center: each coordinate must be finite, within 1e5 m");
  if (!(o_.reinsert_jump >= 0 && std::isfinite(o_.reinsert_jump)))
    throw std::invalid_argument("--reinsert-jump: must be >= 0 and finite (metres; 0 = 10 d)");
  if (o_.reinsert_jump == 0) o_.reinsert_jump = 10 * o_.d;
}

proto::Snapshot DumpConverter::convert(DumpFrame f) {
  if (frames_ > 0 && f.timestep <= last_step_)
    throw std::runtime_error(f.where + ": dump timestep " + std::to_string(f.timestep) + " after " +
                             std::to_string(last_step_) +
                             ": frames must come in increasing timestep order (give the files in order)");
  const std::size_t n = f.id.size();
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return f.id[a] < f.id[b]; });
  for (std::size_t k = 1; k < n; ++k)
    if (f.id[order[k]] == f.id[order[k - 1]])
      throw std::runtime_error(f.where + ": dump timestep " + std::to_string(f.timestep) + ": atom id " +
                               std::to_string(f.id[order[k]]) + " appears twice");
  proto::Snapshot s;
  s.id.resize(n);
  for (auto* v : {&s.x, &s.y, &s.z, &s.vx, &s.vy, &s.vz}) v->resize(n);
  if (!f.radius.empty()) s.radius.resize(n);
  std::vector<double> mass(f.mass.empty() ? 0 : n);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = order[k];
    s.id[k] = f.id[i];
    s.x[k] = f.x[i] - o_.center[0];
    s.y[k] = o_.dim == 2 ? 0.0 : f.y[i] - o_.center[1];
    s.z[k] = f.z[i] - o_.center[2];
    s.vx[k] = f.vx[i];
    s.vy[k] = o_.dim == 2 ? 0.0 : f.vy[i];
    s.vz[k] = f.vz[i];
    if (!f.radius.empty()) s.radius[k] = f.radius[i];
    if (!f.mass.empty()) mass[k] = f.mass[i];
  }
  // crossings since the previous frame, by id
  std::int64_t crossed = 0;
  double crossed_mass = 0;
  const double m0 = o_.density * M_PI / 6.0 * o_.d * o_.d * o_.d;
  auto mass_of = [&](std::size_t k) {
    if (!mass.empty()) return mass[k];
    return s.radius.empty() ? m0 : o_.density * 4.0 / 3.0 * M_PI * std::pow(s.radius[k], 3);
  };
  std::unordered_map<std::int64_t, std::pair<double, double>> now_z;  // id -> (z, mass)
  now_z.reserve(n);
  for (std::size_t k = 0; k < n; ++k) now_z.emplace(s.id[k], std::pair{s.z[k], mass_of(k)});
  if (frames_ > 0) {
    for (std::size_t k = 0; k < n; ++k) {
      auto it = prev_z_.find(s.id[k]);
      if (it == prev_z_.end()) continue;
      const double z0 = it->second.first, z1 = s.z[k];
      const double m = mass_of(k);
      const bool jumped = z1 - z0 > o_.reinsert_jump;
      int c = 0;
      if (z0 >= 0 && (z1 < 0 || jumped))
        c = 1;
      else if (z0 < 0 && z1 >= 0 && !jumped)
        c = -1;
      crossed += c;
      crossed_mass += c * m;
    }
    for (const auto& [id, zm] : prev_z_)
      if (zm.first >= 0 && !now_z.count(id)) {
        ++crossed;
        crossed_mass += zm.second;
      }
  }
  prev_z_ = std::move(now_z);
  s.header.step = f.timestep;
  s.header.time = o_.dt > 0 ? static_cast<double>(f.timestep) * o_.dt : static_cast<double>(f.timestep);
  s.header.discharge_time = o_.dt > 0 ? static_cast<double>(f.timestep - o_.open_step) * o_.dt
                                      : static_cast<double>(f.timestep - o_.open_step);
  s.header.count = n;
  s.header.crossed = crossed;
  s.header.crossed_mass = crossed_mass;
  // what the collector would refuse, said here with the frame's line (not sent, then refused for ever)
  try {
    if (!std::isfinite(crossed_mass_ + crossed_mass))
      throw std::invalid_argument("the crossed mass is not finite (too large masses, or --density?)");
    proto::check_snapshot(s.header, proto::arrays_of(s));
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(f.where + ": dump timestep " + std::to_string(f.timestep) + ": " + e.what());
  }
  last_step_ = f.timestep;
  ++frames_;
  crossed_ += crossed;
  crossed_mass_ += crossed_mass;
  return s;
}

proto::RunInfo DumpConverter::run_info(const std::string& run_id, std::int64_t particles, double interval) const {
  proto::RunInfo r;
  r.run_id = run_id;
  r.source = "import-dump";
  r.dim = o_.dim;
  r.d = o_.d;
  r.aperture_radius = o_.aperture_radius;
  r.silo_radius = o_.silo_radius;
  r.density = o_.density;
  r.gravity = o_.gravity;
  r.dt = o_.dt;
  r.snapshot_interval = interval;
  r.particles = particles;
  return r;
}

}  // namespace siloflow::collector
