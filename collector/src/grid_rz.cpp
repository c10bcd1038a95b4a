#include "siloflow/collector/grid_rz.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace siloflow::collector {

BinAxis::BinAxis(double origin, double spacing, int n, double half) : spacing_(spacing), half_(half) {
  if (n < 1 || !(spacing > 0) || !(half > 0))
    throw std::invalid_argument("BinAxis: need n >= 1, spacing > 0, half > 0");
  centres_.resize(n);
  for (int i = 0; i < n; ++i) centres_[i] = origin + i * spacing;

  // Distinct edges, sorted.
  std::vector<double> e;
  e.reserve(2 * n);
  for (int i = 0; i < n; ++i) {
    e.push_back(lo(i));
    e.push_back(hi(i));
  }
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  const int m = static_cast<int>(e.size());
  edges_ = e;
  edges_.push_back(std::numeric_limits<double>::infinity());

  // Windows in terms of elementary cells; cell j = [e_j, e_{j+1}).
  auto pos = [&](double v) { return static_cast<int>(std::lower_bound(e.begin(), e.end(), v) - e.begin()); };
  std::vector<int> covered(m, 0);
  std::vector<int> jb(n), je(n);
  for (int i = 0; i < n; ++i) {
    jb[i] = pos(lo(i));
    je[i] = pos(hi(i));  // exclusive
    for (int j = jb[i]; j < je[i]; ++j) covered[j] = 1;
  }
  cell_index_.assign(m, -1);
  ncells_ = 0;
  for (int j = 0; j < m; ++j)
    if (covered[j]) cell_index_[j] = ncells_++;
  cell_begin_.resize(n);
  cell_end_.resize(n);
  for (int i = 0; i < n; ++i) {
    cell_begin_[i] = cell_index_[jb[i]];
    cell_end_[i] = cell_index_[je[i] - 1] + 1;
  }

  // Lookup table: about four slots per elementary cell.
  e0_ = e.front();
  const double range = e.back() - e.front();
  const std::size_t slots = std::clamp<std::size_t>(4 * static_cast<std::size_t>(m), 64, std::size_t{1} << 22);
  const double delta = range / static_cast<double>(slots);
  inv_delta_ = 1.0 / delta;
  const std::size_t tsize = slots + 2;
  table_.resize(tsize);
  for (std::size_t t = 0; t < tsize; ++t) {
    const double x = e0_ + static_cast<double>(t) * delta;
    // last edge <= x (cell holding x); clamp into [0, m-1]
    int j = static_cast<int>(std::upper_bound(e.begin(), e.end(), x) - e.begin()) - 1;
    table_[t] = std::clamp(j, 0, m - 1);
  }
  t_end_ = static_cast<double>(tsize);
}

double box_bin_volume(int dim, double rc, double h_r, double h_z) {
  const double ro = rc + h_r, ri = std::max(rc - h_r, 0.0);
  if (dim == 3) return std::numbers::pi * (ro * ro - ri * ri) * 2 * h_z;
  return 2 * (ro - ri) * 2 * h_z;
}

}  // namespace siloflow::collector
