#include "siloflow/sim/state_io.hpp"

#include <hdf5.h>

#include <array>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

#include "siloflow/common/atomic_file.hpp"
#include "state_detail.hpp"
#include "state_h5.hpp"

namespace siloflow::sim::io {
namespace {

using namespace detail;
using namespace common::hdf5;

constexpr std::int64_t kStateVersion = 1;  // root attribute siloflow_state_version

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
  common::replace_atomically(path, [&](const std::string& tmp) {
    if (format == Format::csv) return write_csv(tmp, grains);
    const QuietHdf5 quiet;
    naming(path, [&] { write_h5_state(tmp, grains); });
  });
}

}  // namespace siloflow::sim::io
