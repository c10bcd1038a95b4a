#pragma once
// The touching pairs of a stretch of the Verlet list, gathered so that the
// Hertz-Mindlin law runs over them in SIMD lanes (Google Highway, the widest
// instruction set the processor has, chosen at run time: AVX-512, AVX2, SSE4 or
// plain scalar lanes).
//
// The pair loop (forces.hpp, batched_pair_loop) tests each list entry's distance
// without a branch on the outcome and appends the entry; only a touching one
// advances the count, so the batch holds the touching pairs in list order. When the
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

struct ContactBatch {
  // Touching pairs per batch; the arrays hold a few more: the slot the next entry is
  // written into, and the copies of the last pair that fill the last lanes.
  static constexpr std::size_t kCapacity = 128;
  static constexpr std::size_t kSlots = kCapacity + 16;

  std::size_t n = 0;  // touching pairs held
  // inputs: the grains (owner i, partner j), the list entry k, and i - j as the
  // distance test computed it
  alignas(64) std::int32_t i[kSlots];
  alignas(64) std::int32_t j[kSlots];
  alignas(64) std::int32_t k[kSlots];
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

// Runs the law over pairs [0, b.n) of the batch: reads the grains' radii, masses,
// velocities and spins from p and each pair's history from histories[b.k[c]] (not
// written), writes the outputs. dt is the time step of the history update.
void hertz_mindlin_batch(const contact::HertzMindlin& law, const Particles& p, const Vec3* histories, ContactBatch& b,
                         double dt);

// The instruction set the kernel runs with on this processor ("AVX3_ZEN4", "AVX2", ...).
const char* contact_kernel_target();
// The instruction sets compiled in and supported here (for the tests), and a way to
// restrict the kernel to one of them (0: the best again).
std::vector<std::int64_t> contact_kernel_targets();
const char* contact_kernel_target_name(std::int64_t target);
void force_contact_kernel_target(std::int64_t target);

}  // namespace siloflow::sim
