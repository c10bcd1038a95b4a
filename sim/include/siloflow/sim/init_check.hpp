#pragma once
// The check of a state given as a run's start (io.init_file, `bench --state`), made before
// any step: a state from another geometry, a broken export or a mistyped file otherwise
// runs, explodes or silently measures something else.
//
//   - at least one grain;
//   - 2D (quasi-2D): every centre in the plane y = 0 (within 1e-6 d);
//   - no grain overlapping a wall, or another grain, by more than io.init_max_overlap of
//     its diameter (of the smaller one for a pair). A soft packing under its own weight
//     overlaps by well under 1 % (E = 7.2e7 Pa, 260 d of grains above: ~0.4 %); a centre
//     beyond a wall overlaps it by more than a radius. Grains below the plate (leaving
//     through the aperture) touch nothing and pass.
//
// Throws std::invalid_argument starting with `source` (e.g. "io.init_file grains.csv"),
// naming the grain (id and row in the file's order) and the key that allows more.
#include <string>

#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/spec.hpp"

namespace siloflow::sim {

void check_initial_state(const SimSpec& spec, const Particles& grains, const std::string& source, bool aperture_open);

}  // namespace siloflow::sim
