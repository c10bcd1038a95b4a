#pragma once
// Private to the sim library: what the state files (state_io.cpp, state_csv.cpp) and
// the checkpoints (checkpoint_io.cpp) share: the file format by extension, the grain
// rows of a state file, and the CSV reader and writer.
#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "siloflow/sim/particles.hpp"

namespace siloflow::sim::io::detail {

// ---------------------------------------------------------------------------
// Files

enum class Format { csv, hdf5 };

inline Format format_of(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".csv") return Format::csv;
  if (ext == ".h5" || ext == ".hdf5") return Format::hdf5;
  throw std::runtime_error(path + ": unknown state file type \"" + ext + "\" (expected .csv, .h5 or .hdf5)");
}

// ---------------------------------------------------------------------------
// Grain rows, shared by CSV and HDF5 state files

// The ten columns of a state file, in the order of a header-less CSV file.
constexpr std::array<const char*, 10> kColumns = {"x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "d"};
constexpr std::size_t kDiameter = 9;

// The nine columns stored as they are (d is stored as 2 r).
constexpr std::array<Array<double> Particles::*, 9> kKinematics = {&Particles::x,  &Particles::y,  &Particles::z,
                                                                   &Particles::vx, &Particles::vy, &Particles::vz,
                                                                   &Particles::wx, &Particles::wy, &Particles::wz};

using Row = std::array<double, kColumns.size()>;

// What is wrong with one row, or "" when nothing is.
inline std::string row_problem(const Row& v) {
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

inline void add_row(Particles& p, std::int64_t id, const Row& v, double density) {
  p.add(id, Vec3{v[0], v[1], v[2]}, Vec3{v[3], v[4], v[5]}, Vec3{v[6], v[7], v[8]}, 0.5 * v[kDiameter], density);
}

inline Row row_of(const Particles& p, std::size_t i) {
  return {p.x[i], p.y[i], p.z[i], p.vx[i], p.vy[i], p.vz[i], p.wx[i], p.wy[i], p.wz[i], 2.0 * p.radius[i]};
}

// Ids are the grains' identities: each must appear once.
inline void check_unique_ids(const std::string& path, const Particles& p) {
  std::vector<std::int64_t> ids(p.id.begin(), p.id.end());
  std::sort(ids.begin(), ids.end());
  const auto twice = std::adjacent_find(ids.begin(), ids.end());
  if (twice != ids.end()) throw std::runtime_error(path + ": id " + std::to_string(*twice) + " appears more than once");
}

// CSV state files (state_csv.cpp): the layout in state_io.hpp.
Particles read_csv(const std::string& path, double density);
void write_csv(const std::string& path, const Particles& p);

}  // namespace siloflow::sim::io::detail
