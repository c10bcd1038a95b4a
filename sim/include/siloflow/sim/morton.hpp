#pragma once
// Grains re-ordered along a space-filling curve (Morton / Z order), so that grains
// near each other in space are near each other in the arrays: the pair loop then
// reads its partners' positions and velocities from lines already in cache instead
// of from anywhere in a few MB. Re-insertion scrambles the order (a grain that
// leaves at the bottom keeps its index and reappears at the top), so the order is
// restored every few list builds (run.sort_every).
//
// The curve: each grain's cell (side `cell`, from the lowest corner of the grains'
// bounding box) in x, y, z (2D: x, z), the cell indices' bits interleaved into one
// 64-bit key (21 bits per axis in 3D, 32 in 2D), grains sorted by (key, old index),
// so the order is a function of the positions alone and ties keep their order.
//
// Re-ordering changes nothing physical: every per-grain array moves with its grain
// (ids, the wall-contact history, the list's build positions), and each listed pair
// keeps its tangential history. A pair whose two grains swap order is stored under
// the other grain, and its history, the displacement of the first grain relative to
// the second, changes sign (NeighborList::permute). The force of a pair computed from
// either side is then the exact negative (IEEE subtraction is antisymmetric), so the
// only difference a re-order makes is the order in which forces are summed.
#include <cstdint>
#include <vector>

#include "siloflow/sim/particles.hpp"

namespace siloflow::sim {

// The Morton order of the grains: old_of_new[k] is the index of the grain that goes
// to place k. `dim` 2 interleaves x and z only.
std::vector<std::uint32_t> morton_order(const Particles& p, double cell, int dim);

// The inverse permutation: new_of_old[old_of_new[k]] = k.
std::vector<std::uint32_t> inverse_permutation(const std::vector<std::uint32_t>& old_of_new);

// Re-orders a per-grain array with `stride` values per grain (e.g. the wall-history
// slots): grain old_of_new[k]'s values go to place k.
template <class T, class A>
void apply_order(std::vector<T, A>& v, const std::vector<std::uint32_t>& old_of_new, std::size_t stride = 1) {
  std::vector<T, A> out(v.size());
  for (std::size_t k = 0; k < old_of_new.size(); ++k)
    for (std::size_t s = 0; s < stride; ++s) out[stride * k + s] = v[stride * old_of_new[k] + s];
  v.swap(out);
}

}  // namespace siloflow::sim
