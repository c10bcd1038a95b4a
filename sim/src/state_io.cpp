#include "siloflow/sim/state_io.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numeric>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "siloflow/common/atomic_file.hpp"
#include "siloflow/common/hdf5.hpp"
#include "siloflow/sim/walls.hpp"

namespace siloflow::sim::io {
namespace {

constexpr std::int64_t kStateVersion = 1;       // root attribute siloflow_state_version
constexpr std::int64_t kCheckpointVersion = 1;  // root attribute siloflow_checkpoint_version

// ---------------------------------------------------------------------------
// Files

enum class Format { csv, hdf5 };

Format format_of(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".csv") return Format::csv;
  if (ext == ".h5" || ext == ".hdf5") return Format::hdf5;
  throw std::runtime_error(path + ": unknown state file type \"" + ext + "\" (expected .csv, .h5 or .hdf5)");
}

using common::replace_atomically;  // write PATH.tmp, fsync, rename over PATH

// ---------------------------------------------------------------------------
// Grain rows, shared by CSV and HDF5 state files

// The ten columns of a state file, in the order of a header-less CSV file.
constexpr std::array<const char*, 10> kColumns = {"x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "d"};
constexpr std::size_t kDiameter = 9;

// The nine columns stored as they are (d is stored as 2 r).
constexpr std::array<std::vector<double> Particles::*, 9> kKinematics = {
    &Particles::x,  &Particles::y,  &Particles::z,  &Particles::vx, &Particles::vy,
    &Particles::vz, &Particles::wx, &Particles::wy, &Particles::wz};

using Row = std::array<double, kColumns.size()>;

// What is wrong with one row, or "" when nothing is.
std::string row_problem(const Row& v) {
  char buf[96];
  for (std::size_t k = 0; k < v.size(); ++k) {
    if (!std::isfinite(v[k])) {
      std::snprintf(buf, sizeof buf, "%s = %g: must be finite", kColumns[k], v[k]);
      return buf;
    }
  }
  if (!(v[kDiameter] > 0.0)) {
    std::snprintf(buf, sizeof buf, "d = %.17g: must be > 0", v[kDiameter]);
    return buf;
  }
  return {};
}

void add_row(Particles& p, std::int64_t id, const Row& v, double density) {
  p.add(id, Vec3{v[0], v[1], v[2]}, Vec3{v[3], v[4], v[5]}, Vec3{v[6], v[7], v[8]}, 0.5 * v[kDiameter], density);
}

Row row_of(const Particles& p, std::size_t i) {
  return {p.x[i], p.y[i], p.z[i], p.vx[i], p.vy[i], p.vz[i], p.wx[i], p.wy[i], p.wz[i], 2.0 * p.radius[i]};
}

// Ids are the grains' identities: each must appear once.
void check_unique_ids(const std::string& path, const Particles& p) {
  std::vector<std::int64_t> ids = p.id;
  std::sort(ids.begin(), ids.end());
  const auto twice = std::adjacent_find(ids.begin(), ids.end());
  if (twice != ids.end()) throw std::runtime_error(path + ": id " + std::to_string(*twice) + " appears more than once");
}

// ---------------------------------------------------------------------------
// CSV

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

// ---------------------------------------------------------------------------
// HDF5 helpers. They throw std::runtime_error (common::hdf5::Hdf5Error) with
// messages that do not name the file; the public functions prefix the path (see
// `naming`).

using namespace common::hdf5;  // Hid, own, check, QuietHdf5, H5Type

// Runs `body`, naming `path` in the message of any std::runtime_error from it.
template <class Body>
auto naming(const std::string& path, Body&& body) {
  try {
    return body();
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
}

Hid create_file(const std::string& path) {
  return own(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose,
             "cannot create the file " + path);
}

void close_file(Hid& file, const std::string& path) { check(file.close(), "cannot close (flush) the file " + path); }

Hid open_file(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error("no such file");
  if (H5Fis_hdf5(path.c_str()) <= 0) throw std::runtime_error("not an HDF5 file");
  return own(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "cannot open the file");
}

Hid create_group(hid_t loc, const char* name) {
  return own(H5Gcreate2(loc, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
             std::string("cannot create group /") + name);
}

bool has_link(hid_t loc, const char* name) { return H5Lexists(loc, name, H5P_DEFAULT) > 0; }

// The HDF5 path of an open file or group ("/" for the root), for messages.
std::string name_of(hid_t loc) {
  char buf[256] = "";
  H5Iget_name(loc, buf, sizeof buf);
  return buf[0] ? buf : "/";
}

// "/walls/xi": the path of `name` under `loc`.
std::string path_of(hid_t loc, const char* name) {
  const std::string base = name_of(loc);
  return base + (base == "/" ? "" : "/") + name;
}

// "attribute aperture_open of /walls".
std::string attribute_of(hid_t loc, const char* name) {
  return std::string("attribute ") + name + " of " + name_of(loc);
}

Hid open_group(hid_t loc, const char* name) {
  if (!has_link(loc, name)) throw std::runtime_error("missing group " + path_of(loc, name));
  return own(H5Gopen2(loc, name, H5P_DEFAULT), H5Gclose, "cannot open group " + path_of(loc, name));
}

void write_dataset(hid_t loc, const char* name, const std::vector<hsize_t>& dims, hid_t file_type, hid_t memory_type,
                   const void* data) {
  const Hid space = own(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose,
                        "cannot make the dataspace of " + path_of(loc, name));
  const Hid set = own(H5Dcreate2(loc, name, file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose,
                      "cannot create dataset " + path_of(loc, name));
  const bool empty = std::find(dims.begin(), dims.end(), hsize_t{0}) != dims.end();
  if (!empty)
    check(H5Dwrite(set.get(), memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data),
          "cannot write dataset " + path_of(loc, name));
}

template <class T>
void write_array(hid_t loc, const char* name, const std::vector<T>& v) {
  write_dataset(loc, name, {v.size()}, H5Type<T>::file(), H5Type<T>::memory(), v.data());
}

// Vectors as an array of shape dims x 3 (dims: the leading dimensions).
void write_vec3s(hid_t loc, const char* name, std::vector<hsize_t> dims, const std::vector<Vec3>& v) {
  std::vector<double> flat;
  flat.reserve(3 * v.size());
  for (const Vec3& a : v) flat.insert(flat.end(), {a.x, a.y, a.z});
  dims.push_back(3);
  write_dataset(loc, name, dims, H5Type<double>::file(), H5Type<double>::memory(), flat.data());
}

// A dataset of T (any stored width; integers only into integers) with its shape.
template <class T>
std::vector<T> read_dataset(hid_t loc, const char* name, std::vector<hsize_t>& dims) {
  if (!has_link(loc, name)) throw std::runtime_error("missing dataset " + path_of(loc, name));
  const Hid set = own(H5Dopen2(loc, name, H5P_DEFAULT), H5Dclose, "cannot open dataset " + path_of(loc, name));
  const Hid type = own(H5Dget_type(set.get()), H5Tclose, "cannot read the type of " + path_of(loc, name));
  const H5T_class_t cls = H5Tget_class(type.get());
  const bool numeric = cls == H5T_INTEGER || (cls == H5T_FLOAT && std::is_floating_point_v<T>);
  if (!numeric)
    throw std::runtime_error("dataset " + path_of(loc, name) + " holds " +
                             (cls == H5T_FLOAT ? "floating-point numbers, expected integers" : "no numbers"));
  const Hid space = own(H5Dget_space(set.get()), H5Sclose, "cannot read the shape of " + path_of(loc, name));
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) throw std::runtime_error("cannot read the shape of " + path_of(loc, name));
  dims.assign(static_cast<std::size_t>(rank), 0);
  H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  hsize_t count = 1;
  for (const hsize_t n : dims) count *= n;
  std::vector<T> v(count);
  if (count > 0)
    check(H5Dread(set.get(), H5Type<T>::memory(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()),
          "cannot read dataset " + path_of(loc, name));
  return v;
}

std::string shape_text(const std::vector<hsize_t>& dims) {
  std::string s = "(";
  for (std::size_t k = 0; k < dims.size(); ++k) s += (k ? ", " : "") + std::to_string(dims[k]);
  return s + ")";
}

// A 1-D dataset; `length` when given is the required number of values.
template <class T>
std::vector<T> read_array(hid_t loc, const char* name, std::optional<std::size_t> length = {}) {
  std::vector<hsize_t> dims;
  std::vector<T> v = read_dataset<T>(loc, name, dims);
  if (dims.size() != 1)
    throw std::runtime_error("dataset " + path_of(loc, name) + " has shape " + shape_text(dims) + ", expected 1-D");
  if (length && v.size() != *length)
    throw std::runtime_error("dataset " + path_of(loc, name) + " has " + std::to_string(v.size()) +
                             " values, expected " + std::to_string(*length));
  return v;
}

// An array of shape lead x 3, as vectors.
std::vector<Vec3> read_vec3s(hid_t loc, const char* name, std::vector<hsize_t> lead) {
  std::vector<hsize_t> dims;
  const std::vector<double> flat = read_dataset<double>(loc, name, dims);
  lead.push_back(3);
  if (dims != lead)
    throw std::runtime_error("dataset " + path_of(loc, name) + " has shape " + shape_text(dims) + ", expected " +
                             shape_text(lead));
  std::vector<Vec3> v(flat.size() / 3);
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = Vec3{flat[3 * k], flat[3 * k + 1], flat[3 * k + 2]};
  return v;
}

template <class T>
void write_attribute(hid_t loc, const char* name, T value) {
  const Hid space = own(H5Screate(H5S_SCALAR), H5Sclose, "cannot make the dataspace of " + attribute_of(loc, name));
  const Hid attr = own(H5Acreate2(loc, name, H5Type<T>::file(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                       "cannot create " + attribute_of(loc, name));
  check(H5Awrite(attr.get(), H5Type<T>::memory(), &value), "cannot write " + attribute_of(loc, name));
}

void write_flag(hid_t loc, const char* name, bool value) { write_attribute<std::uint8_t>(loc, name, value ? 1 : 0); }

template <class T>
T read_attribute(hid_t loc, const char* name) {
  if (H5Aexists(loc, name) <= 0) throw std::runtime_error("missing " + attribute_of(loc, name));
  const Hid attr = own(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose, "cannot open " + attribute_of(loc, name));
  const Hid space = own(H5Aget_space(attr.get()), H5Sclose, "cannot read the shape of " + attribute_of(loc, name));
  if (H5Sget_simple_extent_npoints(space.get()) != 1)
    throw std::runtime_error(attribute_of(loc, name) + " is not a single value");
  T value{};
  check(H5Aread(attr.get(), H5Type<T>::memory(), &value), "cannot read " + attribute_of(loc, name));
  return value;
}

bool read_flag(hid_t loc, const char* name) { return read_attribute<std::uint8_t>(loc, name) != 0; }

// A fixed-length, null-padded UTF-8 string type of `size` bytes (HDF5 needs >= 1).
Hid string_type(std::size_t size) {
  Hid type = own(H5Tcopy(H5T_C_S1), H5Tclose, "cannot make a string type");
  check(H5Tset_size(type.get(), std::max<std::size_t>(1, size)), "cannot size a string type");
  check(H5Tset_strpad(type.get(), H5T_STR_NULLPAD), "cannot make a string type");
  check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "cannot make a string type");
  return type;
}

// A text as a scalar string dataset (no size limit, unlike attributes).
void write_text(hid_t loc, const char* name, const std::string& text) {
  const Hid type = string_type(text.size());
  const Hid space = own(H5Screate(H5S_SCALAR), H5Sclose, "cannot make the dataspace of " + path_of(loc, name));
  const Hid set = own(H5Dcreate2(loc, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose,
                      "cannot create dataset " + path_of(loc, name));
  std::vector<char> buf(std::max<std::size_t>(1, text.size()), '\0');
  std::copy(text.begin(), text.end(), buf.begin());
  check(H5Dwrite(set.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()),
        "cannot write dataset " + path_of(loc, name));
}

std::string read_text(hid_t loc, const char* name) {
  if (!has_link(loc, name)) throw std::runtime_error("missing dataset " + path_of(loc, name));
  const Hid set = own(H5Dopen2(loc, name, H5P_DEFAULT), H5Dclose, "cannot open dataset " + path_of(loc, name));
  const Hid stored = own(H5Dget_type(set.get()), H5Tclose, "cannot read the type of " + path_of(loc, name));
  if (H5Tget_class(stored.get()) != H5T_STRING || H5Tis_variable_str(stored.get()) != 0)
    throw std::runtime_error("dataset " + path_of(loc, name) + " is not a fixed-length string");
  const std::size_t size = H5Tget_size(stored.get());
  const Hid type = string_type(size);
  std::vector<char> buf(size, '\0');
  check(H5Dread(set.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()),
        "cannot read dataset " + path_of(loc, name));
  return std::string(buf.data(), std::find(buf.begin(), buf.end(), '\0') - buf.begin());
}

// ---------------------------------------------------------------------------
// HDF5 state files

void write_h5_state(const std::string& tmp, const Particles& p) {
  Hid file = create_file(tmp);
  write_attribute(file.get(), "siloflow_state_version", kStateVersion);
  write_array(file.get(), "id", p.id);
  for (std::size_t k = 0; k < kKinematics.size(); ++k) write_array(file.get(), kColumns[k], p.*kKinematics[k]);
  std::vector<double> d(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) d[i] = 2.0 * p.radius[i];
  write_array(file.get(), kColumns[kDiameter], d);
  close_file(file, tmp);
}

Particles read_h5_state(const std::string& path, double density) {
  const Hid file = open_file(path);
  std::array<std::vector<double>, kColumns.size()> columns;
  columns[0] = read_array<double>(file.get(), kColumns[0]);
  const std::size_t n = columns[0].size();
  for (std::size_t k = 1; k < kColumns.size(); ++k) columns[k] = read_array<double>(file.get(), kColumns[k], n);
  std::vector<std::int64_t> id(n);
  if (has_link(file.get(), "id"))
    id = read_array<std::int64_t>(file.get(), "id", n);
  else
    std::iota(id.begin(), id.end(), 0);
  Particles p;
  for (std::size_t i = 0; i < n; ++i) {
    Row v;
    for (std::size_t k = 0; k < v.size(); ++k) v[k] = columns[k][i];
    if (const auto problem = row_problem(v); !problem.empty())
      throw std::runtime_error("row " + std::to_string(i) + " of the datasets: " + problem);
    add_row(p, id[i], v, density);
  }
  return p;
}

// ---------------------------------------------------------------------------
// Checkpoints

// Every per-grain array of Particles but id, as (dataset name, member).
struct GrainArray {
  const char* name;
  std::vector<double> Particles::*member;
};
constexpr std::array<GrainArray, 18> kGrainArrays = {{
    {"x", &Particles::x},
    {"y", &Particles::y},
    {"z", &Particles::z},
    {"vx", &Particles::vx},
    {"vy", &Particles::vy},
    {"vz", &Particles::vz},
    {"wx", &Particles::wx},
    {"wy", &Particles::wy},
    {"wz", &Particles::wz},
    {"fx", &Particles::fx},
    {"fy", &Particles::fy},
    {"fz", &Particles::fz},
    {"tx", &Particles::tx},
    {"ty", &Particles::ty},
    {"tz", &Particles::tz},
    {"radius", &Particles::radius},
    {"mass", &Particles::mass},
    {"inertia", &Particles::inertia},
}};

void write_checkpoint_to(hid_t file, const Checkpoint& cp) {
  const Simulation::State& s = cp.sim;
  const hsize_t n = s.grains.size();
  write_attribute(file, "siloflow_checkpoint_version", kCheckpointVersion);
  write_text(file, "spec_toml", cp.spec_toml);
  {
    const Hid g = create_group(file, "grains");
    write_array(g.get(), "id", s.grains.id);
    for (const auto& [name, member] : kGrainArrays) write_array(g.get(), name, s.grains.*member);
  }
  {
    const Hid g = create_group(file, "walls");
    write_vec3s(g.get(), "xi", {n, Walls::kSlots}, s.wall_xi);
    write_flag(g.get(), "aperture_open", s.aperture_open);
  }
  {
    const Hid g = create_group(file, "neighbor_list");
    write_array(g.get(), "offsets", s.list.offsets);
    write_array(g.get(), "partner", s.list.partner);
    write_vec3s(g.get(), "xi", {s.list.xi.size()}, s.list.xi);
    write_array(g.get(), "x0", s.list.x0);
    write_array(g.get(), "y0", s.list.y0);
    write_array(g.get(), "z0", s.list.z0);
    write_attribute(g.get(), "builds", s.list.builds);
  }
  {
    const Hid g = create_group(file, "simulation");
    write_attribute(g.get(), "time", s.time);
    write_attribute(g.get(), "step", s.step);
    write_flag(g.get(), "reinsert", s.reinsert);
    write_attribute(g.get(), "insert_z", s.insert_z);
    write_text(g.get(), "rng", s.rng);
  }
  {
    const Hid g = create_group(file, "counters");
    write_attribute(g.get(), "crossed", s.counters.crossed);
    write_attribute(g.get(), "crossed_mass", s.counters.crossed_mass);
    write_attribute(g.get(), "left", s.counters.left);
    write_attribute(g.get(), "reinserted", s.counters.reinserted);
    write_attribute(g.get(), "reinsert_failed", s.counters.reinsert_failed);
  }
  {
    const Hid g = create_group(file, "driver");
    write_attribute(g.get(), "phase", static_cast<std::int32_t>(cp.driver.phase));
    write_attribute(g.get(), "phase_start", cp.driver.phase_start);
    write_attribute(g.get(), "open_time", cp.driver.open_time);
    write_attribute(g.get(), "open_crossed", cp.driver.open_crossed);
    write_attribute(g.get(), "open_crossed_mass", cp.driver.open_crossed_mass);
    // the stream: the run keeps its id and its sequence numbers across restarts
    write_text(g.get(), "run_id", cp.driver.run_id);
    write_attribute(g.get(), "stream_seq", static_cast<std::int64_t>(cp.driver.stream_seq));
    write_attribute(g.get(), "snapshots", cp.driver.snapshots);
    write_attribute(g.get(), "snap_crossed", cp.driver.snap_crossed);
    write_attribute(g.get(), "snap_crossed_mass", cp.driver.snap_crossed_mass);
  }
}

// The list must index only existing grains and entries (the pair loop trusts it).
void check_list(const NeighborList::State& list, std::size_t n) {
  if (list.offsets.size() != n + 1)
    throw std::runtime_error("neighbor_list/offsets has " + std::to_string(list.offsets.size()) + " values, expected " +
                             std::to_string(n + 1) + " (grains + 1)");
  if (list.offsets.front() != 0 || list.offsets.back() != list.partner.size() ||
      !std::is_sorted(list.offsets.begin(), list.offsets.end()))
    throw std::runtime_error("neighbor_list/offsets: must rise from 0 to the length of neighbor_list/partner");
  for (const std::uint32_t j : list.partner)
    if (j >= n) throw std::runtime_error("neighbor_list/partner: index " + std::to_string(j) + " is not a grain");
}

Checkpoint read_checkpoint_from(hid_t file) {
  if (H5Aexists(file, "siloflow_checkpoint_version") <= 0)
    throw std::runtime_error("not a siloflow checkpoint (no attribute siloflow_checkpoint_version of /)");
  const auto version = read_attribute<std::int64_t>(file, "siloflow_checkpoint_version");
  if (version != kCheckpointVersion)
    throw std::runtime_error("checkpoint version " + std::to_string(version) + "; this siloflow reads version " +
                             std::to_string(kCheckpointVersion));
  Checkpoint cp;
  Simulation::State& s = cp.sim;
  cp.spec_toml = read_text(file, "spec_toml");
  {
    const Hid g = open_group(file, "grains");
    s.grains.id = read_array<std::int64_t>(g.get(), "id");
    for (const auto& [name, member] : kGrainArrays)
      s.grains.*member = read_array<double>(g.get(), name, s.grains.size());
  }
  const hsize_t n = s.grains.size();
  {
    const Hid g = open_group(file, "walls");
    s.wall_xi = read_vec3s(g.get(), "xi", {n, Walls::kSlots});
    s.aperture_open = read_flag(g.get(), "aperture_open");
  }
  {
    const Hid g = open_group(file, "neighbor_list");
    s.list.offsets = read_array<std::uint32_t>(g.get(), "offsets");
    s.list.partner = read_array<std::uint32_t>(g.get(), "partner");
    s.list.xi = read_vec3s(g.get(), "xi", {s.list.partner.size()});
    s.list.x0 = read_array<double>(g.get(), "x0", n);
    s.list.y0 = read_array<double>(g.get(), "y0", n);
    s.list.z0 = read_array<double>(g.get(), "z0", n);
    s.list.builds = read_attribute<std::int64_t>(g.get(), "builds");
    check_list(s.list, n);
  }
  {
    const Hid g = open_group(file, "simulation");
    s.time = read_attribute<double>(g.get(), "time");
    s.step = read_attribute<std::int64_t>(g.get(), "step");
    s.reinsert = read_flag(g.get(), "reinsert");
    // checkpoints from before the fixed insertion height lack it: fixed again at the next re-insertion
    s.insert_z = H5Aexists(g.get(), "insert_z") > 0 ? read_attribute<double>(g.get(), "insert_z") : -1.0;
    s.rng = read_text(g.get(), "rng");
  }
  {
    const Hid g = open_group(file, "counters");
    s.counters.crossed = read_attribute<std::int64_t>(g.get(), "crossed");
    s.counters.crossed_mass = read_attribute<double>(g.get(), "crossed_mass");
    s.counters.left = read_attribute<std::int64_t>(g.get(), "left");
    s.counters.reinserted = read_attribute<std::int64_t>(g.get(), "reinserted");
    s.counters.reinsert_failed = read_attribute<std::int64_t>(g.get(), "reinsert_failed");
  }
  {
    const Hid g = open_group(file, "driver");
    const auto phase = read_attribute<std::int32_t>(g.get(), "phase");
    if (phase < static_cast<int>(Phase::settle) || phase > static_cast<int>(Phase::done))
      throw std::runtime_error("driver/phase = " + std::to_string(phase) +
                               ": must be 0 (settle), 1 (discharge) or 2 (done)");
    cp.driver.phase = static_cast<Phase>(phase);
    cp.driver.phase_start = read_attribute<double>(g.get(), "phase_start");
    cp.driver.open_time = read_attribute<double>(g.get(), "open_time");
    cp.driver.open_crossed = read_attribute<std::int64_t>(g.get(), "open_crossed");
    cp.driver.open_crossed_mass = read_attribute<double>(g.get(), "open_crossed_mass");
    if (H5Aexists(g.get(), "stream_seq") > 0) {  // checkpoints from before streaming lack these
      cp.driver.run_id = read_text(g.get(), "run_id");
      cp.driver.stream_seq = static_cast<std::uint64_t>(read_attribute<std::int64_t>(g.get(), "stream_seq"));
      cp.driver.snapshots = read_attribute<std::int64_t>(g.get(), "snapshots");
      cp.driver.snap_crossed = read_attribute<std::int64_t>(g.get(), "snap_crossed");
      cp.driver.snap_crossed_mass = read_attribute<double>(g.get(), "snap_crossed_mass");
    }
  }
  return cp;
}

}  // namespace

Particles read_state(const std::string& path, double density) {
  if (format_of(path) == Format::csv) return read_csv(path, density);
  const QuietHdf5 quiet;
  Particles p = naming(path, [&] { return read_h5_state(path, density); });
  check_unique_ids(path, p);
  return p;
}

void write_state(const std::string& path, const Particles& grains) {
  const Format format = format_of(path);
  replace_atomically(path, [&](const std::string& tmp) {
    if (format == Format::csv) return write_csv(tmp, grains);
    const QuietHdf5 quiet;
    naming(path, [&] { write_h5_state(tmp, grains); });
  });
}

void write_checkpoint(const std::string& path, const Checkpoint& checkpoint) {
  const QuietHdf5 quiet;
  replace_atomically(path, [&](const std::string& tmp) {
    naming(path, [&] {
      Hid file = create_file(tmp);
      write_checkpoint_to(file.get(), checkpoint);
      close_file(file, tmp);
    });
  });
}

Checkpoint read_checkpoint(const std::string& path) {
  const QuietHdf5 quiet;
  return naming(path, [&] {
    const Hid file = open_file(path);
    return read_checkpoint_from(file.get());
  });
}

}  // namespace siloflow::sim::io
