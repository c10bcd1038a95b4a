#include "siloflow/sim/morton.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace siloflow::sim {
namespace {

// The low 21 bits of v spread to every third bit (bit b goes to bit 3 b).
std::uint64_t spread3(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

// The low 32 bits of v spread to every second bit.
std::uint64_t spread2(std::uint64_t v) {
  v &= 0xffffffffULL;
  v = (v | v << 16) & 0x0000ffff0000ffffULL;
  v = (v | v << 8) & 0x00ff00ff00ff00ffULL;
  v = (v | v << 4) & 0x0f0f0f0f0f0f0f0fULL;
  v = (v | v << 2) & 0x3333333333333333ULL;
  v = (v | v << 1) & 0x5555555555555555ULL;
  return v;
}

}  // namespace

std::vector<std::uint32_t> morton_order(const Particles& p, double cell, int dim) {
  const std::size_t n = p.size();
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  if (n < 2 || !(cell > 0)) return order;
  double lo[3] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
                  std::numeric_limits<double>::max()};
  for (std::size_t i = 0; i < n; ++i) {
    lo[0] = std::min(lo[0], p.x[i]);
    lo[1] = std::min(lo[1], p.y[i]);
    lo[2] = std::min(lo[2], p.z[i]);
  }
  const double max_cell = dim == 3 ? double((1u << 21) - 1) : double(std::numeric_limits<std::uint32_t>::max());
  auto cell_of = [&](double v, int a) {
    const double c = std::floor((v - lo[a]) / cell);
    return static_cast<std::uint64_t>(std::clamp(c, 0.0, max_cell));  // a far outlier shares the last cell
  };
  std::vector<std::uint64_t> key(n);
  for (std::size_t i = 0; i < n; ++i)
    key[i] = dim == 3
                 ? spread3(cell_of(p.x[i], 0)) | spread3(cell_of(p.y[i], 1)) << 1 | spread3(cell_of(p.z[i], 2)) << 2
                 : spread2(cell_of(p.x[i], 0)) | spread2(cell_of(p.z[i], 2)) << 1;
  std::sort(order.begin(), order.end(),
            [&](std::uint32_t a, std::uint32_t b) { return key[a] != key[b] ? key[a] < key[b] : a < b; });
  return order;
}

std::vector<std::uint32_t> inverse_permutation(const std::vector<std::uint32_t>& old_of_new) {
  std::vector<std::uint32_t> inv(old_of_new.size());
  for (std::size_t k = 0; k < old_of_new.size(); ++k) inv[old_of_new[k]] = static_cast<std::uint32_t>(k);
  return inv;
}

}  // namespace siloflow::sim
