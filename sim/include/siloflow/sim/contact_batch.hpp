#pragma once
// The step's SIMD kernels (Google Highway, the widest instruction set the processor
// has, chosen at run time: AVX-512, AVX2, SSE4 or plain scalar lanes), each bit for bit
// its scalar loop: the touching pairs of a stretch of the Verlet list, gathered so that
// the Hertz-Mindlin law runs over them in SIMD lanes; the step's opening pass
// (open_step); the closing half kick (half_kick_range).
//
// The pair loop (forces.hpp, batched_pair_loop) tests the list entries' distances in
// SIMD lanes too and appends the touching ones (compressed, in list order) to the batch. When the
// batch is full (or the rows end) the kernel computes, for every pair at once, the
// same formulas as contact::HertzMindlin::force and the pair loop's lever arms,
// operation for operation and in the same order (separate multiplies and adds,
// no fused multiply-add; IEEE square roots and divisions), so each lane's result is
// bit for bit the scalar loop's. The loop then adds the forces to the grains in
// list order, as the scalar loop does: the sums, and with them whole runs, are
// bit-identical to the scalar loop's (tests/sim/test_contact_batch.cpp checks this
// for every instruction set compiled in).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "siloflow/sim/contact/hertz_mindlin.hpp"
#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/vec3.hpp"

namespace siloflow::sim {

// Whether every grain has one radius and one mass (a monodisperse packing, as the paper's
// and the reference silo's). The kernels then gather neither array: a pair's radius sum,
// R* = r_i r_j / (r_i + r_j) and m* = m_i m_j / (m_i + m_j) are the same expressions of
// the same two numbers for every pair, computed once, so bit for bit the per-pair ones.
struct GrainSizes {
  bool uniform = false;
  double radius = 0.0, mass = 0.0;  // every grain's, when uniform
  static GrainSizes of(const Particles& p);
};

struct ContactBatch {
  // Touching pairs per batch; the arrays hold a few more: the slot the next entry is
  // written into, and the copies of the last pair that fill the last lanes.
  static constexpr std::size_t kCapacity = 128;
  static constexpr std::size_t kSlots = kCapacity + 16;

  std::size_t n = 0;  // touching pairs held
  // inputs: the grains (owner i, partner j), the list entry k, and i - j as the
  // distance test computed it
  alignas(64) std::int64_t i[kSlots];
  alignas(64) std::int64_t j[kSlots];
  alignas(64) std::int64_t k[kSlots];
  alignas(64) double dx[kSlots];
  alignas(64) double dy[kSlots];
  alignas(64) double dz[kSlots];
  alignas(64) double d2[kSlots];
  // outputs: the force on i (-F on j), the torques on i and on j, the new history
  alignas(64) double fx[kSlots];
  alignas(64) double fy[kSlots];
  alignas(64) double fz[kSlots];
  alignas(64) double tix[kSlots];
  alignas(64) double tiy[kSlots];
  alignas(64) double tiz[kSlots];
  alignas(64) double tjx[kSlots];
  alignas(64) double tjy[kSlots];
  alignas(64) double tjz[kSlots];
  alignas(64) double xix[kSlots];
  alignas(64) double xiy[kSlots];
  alignas(64) double xiz[kSlots];
};

// What the distance tests read and write of a Verlet list (NeighborList's arrays).
struct ListRows {
  const std::uint32_t* offsets;  // row i: entries [offsets[i], offsets[i + 1])
  const std::uint32_t* partner;
  std::size_t entries;
  std::uint8_t* held;  // 1: the entry's history may be nonzero
  Vec3* histories;
};

// The distance tests in SIMD lanes, from entry k of row i on: appends every entry whose
// grains touch to `b` (owner, partner, entry, x_i - x_j and its square, in list order)
// and releases the others (held and history cleared where held), until b is too full
// for another vector of entries or row hi is reached. Returns the row to go on with
// (every row before it is done) and leaves k at the next entry. The same comparisons
// and sums as the scalar pair loop.
std::size_t gather_touching(const Particles& p, const ListRows& rows, std::size_t i, std::uint32_t& k, std::size_t hi,
                            ContactBatch& b, const GrainSizes& sizes = {});

// Runs the law over pairs [0, b.n) of the batch: reads the grains' radii, masses,
// velocities and spins from p and each pair's history from histories[b.k[c]] (not
// written), writes the outputs. dt is the time step of the history update. With uniform
// `sizes` the radii and masses are not read.
void hertz_mindlin_batch(const contact::HertzMindlin& law, const Particles& p, const Vec3* histories, ContactBatch& b,
                         double dt, const GrainSizes& sizes = {});

// The opening of a step over grains [lo, hi) in SIMD lanes (Simulation::step, one call
// per thread): the half kick v += (h F) / m, w += (h T) / I (v_z also -h g), the drift
// x += dt v, the forces and torques zeroed, and the tests on each new position: the
// crossings of z = 0 (counted, their masses summed in grain order), a grain below
// z_exit, a grain more than sqrt(lim2) from its position at the list's build (when x0
// is given). Per lane the scalar expressions in their order: bit for bit the scalar loop.
struct StepOpening {
  double h, dt, g, z_exit, lim2;
  bool quasi2d;                                              // y, v_y, w_x, w_z stay 0
  const double *x0 = nullptr, *y0 = nullptr, *z0 = nullptr;  // the list's build positions (null: none yet)
};
struct StepOpened {
  std::int64_t crossed = 0;  // downward crossings of z = 0 less upward ones
  double crossed_mass = 0.0;
  bool below = false, moved = false;
};
StepOpened open_step(Particles& p, const double* inv_mass, const double* inv_inertia, std::size_t lo, std::size_t hi,
                     const StepOpening& o);

// The half kick over grains [lo, hi) in SIMD lanes: v += (h F) / m (v_z also -h g),
// w += (h T) / I (only v_x, v_z, w_y when quasi2d), bit for bit Simulation::half_kick.
void half_kick_range(Particles& p, const double* inv_mass, const double* inv_inertia, std::size_t lo, std::size_t hi,
                     double h, double g, bool quasi2d);

// The instruction set the kernel runs with on this processor ("AVX3", "AVX2", "SSE4", "SCALAR").
const char* contact_kernel_target();
// The instruction sets compiled in and supported here (for the tests), and a way to
// restrict the kernel to one of them (0: the best again).
std::vector<std::int64_t> contact_kernel_targets();
const char* contact_kernel_target_name(std::int64_t target);
void force_contact_kernel_target(std::int64_t target);

}  // namespace siloflow::sim
