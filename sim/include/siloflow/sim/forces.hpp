#pragma once
// The contact loops, written once and templated on the contact law so the law
// inlines. Grain pairs come from the Verlet list (each pair once); walls from the
// analytic primitives (walls.hpp) with the same law, R* = r, m* = m.
//
// Walls: only grains marked near a wall at the last list build (Walls::near) are
// tested, once their pair force is complete (the pair loop's per-row epilogue).
//
// Threads: the pair loop is split statically over contiguous ranges of owners
// (add_pair_forces says how the forces owed across ranges are summed), so a run is
// deterministic for a given thread count and race-free without atomics.
// Contact geometry for a pair, n = (x_i - x_j)/|x_i - x_j|:
//   delta = r_i + r_j - |x_i - x_j|,  c_i = -(r_i - delta/2) n,  c_j = (r_j - delta/2) n
//   v_rel = (v_i + w_i x c_i) - (v_j + w_j x c_j)
//   F on i, -F on j;  torque c_i x F on i, c_j x (-F) on j.
// A pair whose overlap has ended has its history reset to zero. A law with a rolling
// torque (Law::kRolling, rolling.hpp) adds T_r to i and -T_r to j (w_rel = w_i - w_j).
#include <cstddef>
#include <memory>
#include <type_traits>
#include <vector>

#include "siloflow/sim/contact/hertz_mindlin.hpp"
#include "siloflow/sim/contact_batch.hpp"
#include "siloflow/sim/neighbor_list.hpp"
#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/prefetch.hpp"
#include "siloflow/sim/threads.hpp"
#include "siloflow/sim/walls.hpp"

namespace siloflow::sim {

// A force and torque one thread owes a grain of another thread's range.
struct ForeignForce {
  std::uint32_t j;
  double f[6];  // fx fy fz tx ty tz
};

// Per-thread lists of the forces owed across ranges and contact batches (owned by the
// Simulation, reused every step: they only grow).
struct ForceBuffers {
  std::vector<std::vector<ForeignForce>> foreign;      // per thread
  std::vector<std::unique_ptr<ContactBatch>> batches;  // per thread (batched_pair_loop)
  ContactBatch& batch(int t) {
    if (batches.size() <= static_cast<std::size_t>(t)) batches.resize(t + 1);
    if (!batches[t]) batches[t] = std::make_unique<ContactBatch>();
    return *batches[t];
  }
};

namespace detail {

// Where a pair's two forces go. Owner i always lies in the running thread's range.
// DirectSink: both into the grain arrays (one thread). RangeSink: the partner j too
// when it lies in the range (j < hi: the list stores a pair under its lower index, so
// j > i >= lo), else into the thread's foreign list, added after a barrier.
struct DirectSink {
  double *fx, *fy, *fz, *tx, *ty, *tz;
  void add(std::size_t i, const Vec3& F, const Vec3& T) const {
    fx[i] += F.x;
    fy[i] += F.y;
    fz[i] += F.z;
    tx[i] += T.x;
    ty[i] += T.y;
    tz[i] += T.z;
  }
  void add_partner(std::size_t j, const Vec3& F, const Vec3& T) const { add(j, F, T); }
};
struct RangeSink {
  DirectSink direct;
  std::size_t hi;
  std::vector<ForeignForce>* foreign;
  void add(std::size_t i, const Vec3& F, const Vec3& T) const { direct.add(i, F, T); }
  void add_partner(std::size_t j, const Vec3& F, const Vec3& T) const {
    if (j < hi)
      direct.add(j, F, T);
    else
      foreign->push_back({static_cast<std::uint32_t>(j), {F.x, F.y, F.z, T.x, T.y, T.z}});
  }
};

// The pair loop over owners [lo, hi). `done(i, i + 1)` runs right after owner i's row: on
// one thread grain i's pair force is then complete (pairs (k, i), k < i, came in
// earlier rows, pairs (i, j) in this one), so the per-grain work that needs it (walls,
// the closing half kick) runs while the grain is in cache.
template <class Law, class Sink, class Done>
void pair_loop(const Law& law_in, const Particles& p, NeighborList& list, double dt, std::size_t lo, std::size_t hi,
               const Sink& sink, bool prefetch, Done&& done) {
  // a local copy: the force stores (doubles) cannot alias it, so its constants stay in registers
  const Law law = law_in;
  const double *x = p.x.data(), *y = p.y.data(), *z = p.z.data();
  const double *vx = p.vx.data(), *vy = p.vy.data(), *vz = p.vz.data();
  const double *wx = p.wx.data(), *wy = p.wy.data(), *wz = p.wz.data();
  const double *rad = p.radius.data(), *mass = p.mass.data(), *inertia = p.inertia.data();
  RowPrefetch ahead(p, list, lo, hi, prefetch);
  for (std::size_t i = lo; i < hi; ++i) {
    ahead.ahead_of(i);
    const std::uint32_t kend = list.end(i);
    const double xi_ = x[i], yi = y[i], zi = z[i], ri = rad[i];
    for (std::uint32_t k = list.begin(i); k < kend; ++k) {
      const std::uint32_t j = list.partner(k);
      const double dx = xi_ - x[j], dy = yi - y[j], dz = zi - z[j];
      const double rsum = ri + rad[j];
      const double d2 = dx * dx + dy * dy + dz * dz;
      if (d2 >= rsum * rsum) {
        list.release(k);
        continue;
      }
      Vec3& xi = list.history(k);
      const double dist = std::sqrt(d2);
      const double delta = rsum - dist;
      const double inv = 1.0 / dist;
      const Vec3 nrm{dx * inv, dy * inv, dz * inv};
      // lever arms r' = r - delta/2; c_i = -r'_i n, c_j = r'_j n, so
      // v_rel = v_i - v_j - (r'_i w_i + r'_j w_j) x n, torques -r'_i (n x F), -r'_j (n x F)
      const double li = ri - 0.5 * delta, lj = rad[j] - 0.5 * delta;
      const Vec3 w_sum{li * wx[i] + lj * wx[j], li * wy[i] + lj * wy[j], li * wz[i] + lj * wz[j]};
      const Vec3 v_rel = Vec3{vx[i] - vx[j], vy[i] - vy[j], vz[i] - vz[j]} - cross(w_sum, nrm);
      const contact::ContactGeometry g{delta, nrm, v_rel, ri * rad[j] / rsum, mass[i] * mass[j] / (mass[i] + mass[j])};
      const Vec3 F = law.force(g, xi, dt);
      const Vec3 nxF = cross(nrm, F);
      if constexpr (Law::kRolling) {  // rolling.hpp: -T_r on j
        const Vec3 w_rel{wx[i] - wx[j], wy[i] - wy[j], wz[i] - wz[j]};
        const double I_eff = inertia[i] * inertia[j] / (inertia[i] + inertia[j]);
        const Vec3 T_r = law.rolling_torque(nrm, w_rel, dot(F, nrm), g.R_eff, I_eff, dt);
        sink.add(i, F, -li * nxF + T_r);
        sink.add_partner(j, -F, -lj * nxF - T_r);
      } else {
        sink.add(i, F, -li * nxF);
        sink.add_partner(j, -F, -lj * nxF);
      }
    }
    done(i, i + 1);
  }
}

// The pair loop of the plain Hertz-Mindlin law with the law in SIMD lanes
// (contact_batch.hpp): the distance tests, in SIMD lanes too, put the touching entries
// into the batch in list order; a full batch goes through the kernel and its forces are
// added in list order, then `done(a, b)` runs for the owners [a, b) whose rows were
// complete before it. Bit for bit the results of pair_loop. `sizes`: GrainSizes::of(p), or {} (always right).
template <class Sink, class Done>
void batched_pair_loop(const contact::HertzMindlin& law, const Particles& p, NeighborList& list, double dt,
                       std::size_t lo, std::size_t hi, const Sink& sink, ContactBatch& b, const GrainSizes& sizes,
                       bool prefetch, Done&& done) {
  std::size_t pending = lo;  // owners from here on still wait for their done()
  auto flush = [&] {
    hertz_mindlin_batch(law, p, list.histories(), b, dt, sizes);
    for (std::size_t c = 0; c < b.n; ++c) {
      const Vec3 F{b.fx[c], b.fy[c], b.fz[c]};
      sink.add(static_cast<std::size_t>(b.i[c]), F, Vec3{b.tix[c], b.tiy[c], b.tiz[c]});
      sink.add_partner(static_cast<std::size_t>(b.j[c]), -F, Vec3{b.tjx[c], b.tjy[c], b.tjz[c]});
      list.history(static_cast<std::uint32_t>(b.k[c])) = Vec3{b.xix[c], b.xiy[c], b.xiz[c]};
    }
    b.n = 0;
  };
  b.n = 0;
  std::size_t i = lo;
  std::uint32_t k = lo < hi ? list.begin(lo) : 0;
  RowPrefetch ahead(p, list, lo, hi, prefetch);
  while (i < hi) {
    ahead.ahead_of(i);
    i = list.gather_touching(p, i, k, hi, b, sizes);  // until the batch is full or the rows end
    flush();
    if (pending < i) done(pending, i), pending = i;  // rows before i are complete
  }
  if (pending < hi) done(pending, hi);
}

// The rows [lo, hi): batched_pair_loop for the plain Hertz-Mindlin law when `simd`,
// pair_loop otherwise (and for every other law).
template <class Law, class Sink, class Done>
void rows(const Law& law, const Particles& p, NeighborList& list, double dt, std::size_t lo, std::size_t hi,
          const Sink& sink, bool simd, const GrainSizes& sizes, bool prefetch, ForceBuffers& buffers, int t,
          Done&& done) {
  if constexpr (std::is_same_v<Law, contact::HertzMindlin>) {
    if (simd) {
      batched_pair_loop(law, p, list, dt, lo, hi, sink, buffers.batch(t), sizes, prefetch, done);
      return;
    }
  }
  (void)buffers;
  (void)t;
  (void)simd;
  (void)sizes;
  pair_loop(law, p, list, dt, lo, hi, sink, prefetch, done);
}

}  // namespace detail

// Adds grain i's wall forces; wall_xi holds Walls::kSlots history vectors per grain,
// and the slots of the walls it does not touch are cleared.
template <class Law>
void add_wall_force(const Law& law, const Walls& walls, Particles& p, std::vector<Vec3>& wall_xi, double dt,
                    std::size_t i) {
  const Vec3 pos{p.x[i], p.y[i], p.z[i]};
  const double r = p.radius[i];
  bool touched[Walls::kSlots] = {false, false, false};
  walls.for_each_contact(pos, r, [&](int slot, double delta, const Vec3& nrm) {
    touched[slot] = true;
    const Vec3 c_i = -(r - 0.5 * delta) * nrm;
    const Vec3 v_rel = Vec3{p.vx[i], p.vy[i], p.vz[i]} + cross(Vec3{p.wx[i], p.wy[i], p.wz[i]}, c_i);
    const contact::ContactGeometry g{delta, nrm, v_rel, r, p.mass[i]};
    const Vec3 F = law.force(g, wall_xi[Walls::kSlots * i + slot], dt);
    Vec3 T = cross(c_i, F);
    if constexpr (Law::kRolling)
      T += law.rolling_torque(nrm, Vec3{p.wx[i], p.wy[i], p.wz[i]}, dot(F, nrm), r, p.inertia[i], dt);
    p.fx[i] += F.x;
    p.fy[i] += F.y;
    p.fz[i] += F.z;
    p.tx[i] += T.x;
    p.ty[i] += T.y;
    p.tz[i] += T.z;
  });
  for (int s = 0; s < Walls::kSlots; ++s)
    if (!touched[s]) wall_xi[Walls::kSlots * i + s] = Vec3{};
}

// Adds contact forces and torques into p.f*, p.t* (which the caller zeroed), then
// calls finish(a, b) once for every range of grains [a, b) whose pair force is complete: on one thread
// right after its row of the list; on several, for the grains of each thread's range
// once the forces other threads owe them are in (same parallel region, after a
// barrier). Threads own contiguous ranges of grains with equal shares of work;
// a thread writes its own grains directly and lists what it owes later ranges
// (ForeignForce): with the grains in Morton order most partners lie in the owner's
// range, so the lists are short and there is no per-thread copy of the force arrays to
// clear and sum. Sums are in a fixed order for a given thread count (own rows in list
// order, then the owed forces by thread), so runs are deterministic and race-free
// without atomics.
// `simd`: the plain Hertz-Mindlin law runs in SIMD lanes (batched_pair_loop; the same
// results bit for bit); `sizes`: GrainSizes::of(p) when known (the kernels then skip the
// radii and masses of a monodisperse packing), or {}. `prefetch`: the loop prefetches
// the lines of the rows ahead (prefetch.hpp; no result changes).
template <class Law, class Finish>
void add_pair_forces(const Law& law, Particles& p, NeighborList& list, double dt, ForceBuffers& buffers, int threads,
                     Finish&& finish, bool simd = true, const GrainSizes& sizes = {}, bool prefetch = false) {
  const std::size_t n = p.size();
  const detail::DirectSink direct{p.fx.data(), p.fy.data(), p.fz.data(), p.tx.data(), p.ty.data(), p.tz.data()};
  if (threads <= 1) {
    detail::rows(law, p, list, dt, 0, n, direct, simd, sizes, prefetch, buffers, 0, finish);
    return;
  }
  if (buffers.foreign.size() != static_cast<std::size_t>(threads)) buffers.foreign.assign(threads, {});
  if (simd)
    for (int t = 0; t < threads; ++t) buffers.batch(t);  // made here, not inside the parallel region
  const std::vector<std::uint64_t>& work = list.work(p);
#pragma omp parallel num_threads(threads)
  {
    const int t = thread_index();
    // static split of the owners with equal shares of work (NeighborList::work: list
    // entries, touching ones weighted by the law's cost); thread t handles [lo, hi)
    auto split = [&](int u) -> std::size_t {
      if (u == threads) return n;
      const std::uint64_t target = work[n] * static_cast<std::uint64_t>(u) / threads;
      std::size_t a = 0, b = n;  // first owner whose work begins at or after target
      while (a < b) {
        const std::size_t m = (a + b) / 2;
        (work[m] < target ? a : b) = m + (work[m] < target ? 1 : 0);
      }
      return a;
    };
    const std::size_t lo = split(t), hi = split(t + 1);
    auto& mine = buffers.foreign[t];
    mine.clear();
    detail::rows(law, p, list, dt, lo, hi, detail::RangeSink{direct, hi, &mine}, simd, sizes, prefetch, buffers, t,
                 [](std::size_t, std::size_t) {});
#pragma omp barrier
    // what the threads before this one owe its grains, in thread order (deterministic)
    for (int u = 0; u < t; ++u)
      for (const ForeignForce& q : buffers.foreign[u])
        if (q.j >= lo && q.j < hi) direct.add(q.j, Vec3{q.f[0], q.f[1], q.f[2]}, Vec3{q.f[3], q.f[4], q.f[5]});
    finish(lo, hi);
  }
}

}  // namespace siloflow::sim
