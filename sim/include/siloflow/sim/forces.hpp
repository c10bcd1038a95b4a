#pragma once
// The contact loops, written once and templated on the contact law so the law
// inlines. Grain pairs come from the Verlet list (each pair once); walls from the
// analytic primitives (walls.hpp) with the same law, R* = r, m* = m.
//
// Threads: the pair loop is split statically over owners; every thread adds into
// its own force/torque buffer, and the buffers are summed in thread order, so a
// run is deterministic for a given thread count and race-free without atomics.
// Contact geometry for a pair, n = (x_i - x_j)/|x_i - x_j|:
//   delta = r_i + r_j - |x_i - x_j|,  c_i = -(r_i - delta/2) n,  c_j = (r_j - delta/2) n
//   v_rel = (v_i + w_i x c_i) - (v_j + w_j x c_j)
//   F on i, -F on j;  torque c_i x F on i, c_j x (-F) on j.
// A pair whose overlap has ended has its history reset to zero.
#include <cstddef>
#include <vector>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "siloflow/sim/contact/hertz_mindlin.hpp"
#include "siloflow/sim/neighbor_list.hpp"
#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/walls.hpp"

namespace siloflow::sim {

// Per-thread accumulation buffers (owned by the Simulation, reused every step).
struct ForceBuffers {
  std::vector<std::vector<double>> f;  // per thread: 6 * n (fx fy fz tx ty tz interleaved)
};

namespace detail {
inline void add(double* b, std::size_t i, const Vec3& F, const Vec3& T) {
  double* q = b + 6 * i;
  q[0] += F.x; q[1] += F.y; q[2] += F.z; q[3] += T.x; q[4] += T.y; q[5] += T.z;
}
}  // namespace detail

// Adds contact forces and torques into p.f*, p.t* (which the caller zeroed).
template <class Law>
void add_pair_forces(const Law& law, Particles& p, NeighborList& list, double dt, ForceBuffers& buffers,
                     int threads) {
  const std::size_t n = p.size();
  if (buffers.f.size() != static_cast<std::size_t>(threads)) buffers.f.assign(threads, {});
#pragma omp parallel num_threads(threads)
  {
#ifdef _OPENMP
    const int t = omp_get_thread_num();
#else
    const int t = 0;
#endif
    auto& buf = buffers.f[t];
    buf.assign(6 * n, 0.0);
    double* b = buf.data();
    const double *x = p.x.data(), *y = p.y.data(), *z = p.z.data();
    const double *vx = p.vx.data(), *vy = p.vy.data(), *vz = p.vz.data();
    const double *wx = p.wx.data(), *wy = p.wy.data(), *wz = p.wz.data();
    const double *rad = p.radius.data(), *mass = p.mass.data();
#pragma omp for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t kend = list.end(i);
      for (std::uint32_t k = list.begin(i); k < kend; ++k) {
        const std::uint32_t j = list.partner(k);
        const double dx = x[i] - x[j], dy = y[i] - y[j], dz = z[i] - z[j];
        const double rsum = rad[i] + rad[j];
        const double d2 = dx * dx + dy * dy + dz * dz;
        Vec3& xi = list.history(k);
        if (d2 >= rsum * rsum) {
          xi = Vec3{};
          continue;
        }
        const double dist = std::sqrt(d2);
        const double delta = rsum - dist;
        const Vec3 nrm{dx / dist, dy / dist, dz / dist};
        const Vec3 c_i = -(rad[i] - 0.5 * delta) * nrm;
        const Vec3 c_j = (rad[j] - 0.5 * delta) * nrm;
        const Vec3 v_rel = (Vec3{vx[i], vy[i], vz[i]} + cross(Vec3{wx[i], wy[i], wz[i]}, c_i)) -
                           (Vec3{vx[j], vy[j], vz[j]} + cross(Vec3{wx[j], wy[j], wz[j]}, c_j));
        const contact::ContactGeometry g{delta, nrm, v_rel, rad[i] * rad[j] / rsum,
                                         mass[i] * mass[j] / (mass[i] + mass[j])};
        const Vec3 F = law.force(g, xi, dt);
        detail::add(b, i, F, cross(c_i, F));
        detail::add(b, j, -F, cross(c_j, -F));
      }
    }
    // reduce in thread order (deterministic)
#pragma omp for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      double s[6] = {0, 0, 0, 0, 0, 0};
      for (int u = 0; u < threads; ++u) {
        const double* q = buffers.f[u].data() + 6 * i;
        for (int c = 0; c < 6; ++c) s[c] += q[c];
      }
      p.fx[i] += s[0]; p.fy[i] += s[1]; p.fz[i] += s[2];
      p.tx[i] += s[3]; p.ty[i] += s[4]; p.tz[i] += s[5];
    }
  }
}

// Adds wall forces; wall_xi holds Walls::kSlots history vectors per grain.
template <class Law>
void add_wall_forces(const Law& law, const Walls& walls, Particles& p, std::vector<Vec3>& wall_xi, double dt,
                     int threads) {
  const std::size_t n = p.size();
  if (walls.kind == GeometryKind::none) return;
#pragma omp parallel for schedule(static) num_threads(threads)
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 pos{p.x[i], p.y[i], p.z[i]};
    const double r = p.radius[i];
    bool touched[Walls::kSlots] = {false, false, false};
    walls.for_each_contact(pos, r, [&](int slot, double delta, const Vec3& nrm) {
      touched[slot] = true;
      const Vec3 c_i = -(r - 0.5 * delta) * nrm;
      const Vec3 v_rel = Vec3{p.vx[i], p.vy[i], p.vz[i]} + cross(Vec3{p.wx[i], p.wy[i], p.wz[i]}, c_i);
      const contact::ContactGeometry g{delta, nrm, v_rel, r, p.mass[i]};
      const Vec3 F = law.force(g, wall_xi[Walls::kSlots * i + slot], dt);
      const Vec3 T = cross(c_i, F);
      p.fx[i] += F.x; p.fy[i] += F.y; p.fz[i] += F.z;
      p.tx[i] += T.x; p.ty[i] += T.y; p.tz[i] += T.z;
    });
    for (int s = 0; s < Walls::kSlots; ++s)
      if (!touched[s]) wall_xi[Walls::kSlots * i + s] = Vec3{};
  }
}

}  // namespace siloflow::sim
