#pragma once
// A packing built without dynamics: sequential deposition (Visscher & Bolsterli, Nature
// 239, 504, 1972; in 2D the "rain model" with restructuring of Meakin & Jullien, J. Phys.
// France 48, 1651, 1987), grain after grain into the silo with its aperture closed.
//
// Each grain falls straight down from a random place over the silo (uniform over the
// cross-section its centre can reach) until it first touches a grain or the floor, then
// rolls without friction, always downhill, touching what it rests on, until it rests
// stably: on the floor, or where gravity points into the cone of its supports' normals (two
// supports in 2D, three in 3D; the side walls count). Grains placed before it do not move.
//
// The rolling is an active-set descent: it moves along the steepest way down that keeps
// the contacts carrying load (the projection of -z onto the cone of their normals), in
// moves of at most 0.05 d, each put back onto its contacts by Newton's minimum-norm
// correction; a move that would overlap something is cut by bisection where it first
// touches, and that becomes a contact; a contact the way down leaves lifts off, and with
// none left the grain falls again. It stops where the way down is zero: -z balanced by
// non-negative normal forces of its supports, a stable rest.
//
// The result: every grain at rest, touching its supports (gaps and overlaps below 1e-9 d),
// none overlapping another, the floor or a wall. In 3D, away from the walls, floor and top,
// the packing fraction is that of Visscher-Bolsterli packings, 0.58 (tests/sim/test_deposit
// checks 0.56-0.60); each grain touches six others on average (three supports of its own,
// and it supports three). Built in O(N) with a grid of cells, 20-27 microseconds a grain
// at 1e6 grains on one core: it replaces the minutes to hours of a dynamic settle (bench.hpp).
#include <cstdint>
#include <functional>
#include <random>

#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/spec.hpp"

namespace siloflow::sim {

// Grains of the spec's count, diameters and density (as fill_silo draws them), deposited
// in the spec's silo (geometry.kind = silo; 2D: in the plane y = 0), at rest.
// `progress`, if given, is called every 4,096 grains with the number placed so far.
Particles deposit_silo(const SimSpec& spec, std::mt19937_64& rng,
                       const std::function<void(std::int64_t)>& progress = {});

}  // namespace siloflow::sim
