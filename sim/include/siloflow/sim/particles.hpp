#pragma once
// Particles as structure of arrays: one contiguous array per quantity, SI units.
// `id` is stable for the life of a run (re-insertion keeps a particle's id);
// arrays are indexed by position in the arrays, which may be re-ordered.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "siloflow/sim/huge_pages.hpp"
#include "siloflow/sim/vec3.hpp"

namespace siloflow::sim {

struct Particles {
  // (Array: a std::vector on huge pages once it is large, huge_pages.hpp)
  Array<std::int64_t> id;
  Array<double> x, y, z;     // centre position [m]
  Array<double> vx, vy, vz;  // velocity [m/s]
  Array<double> wx, wy, wz;  // angular velocity [rad/s]
  Array<double> fx, fy, fz;  // force [N] (recomputed every step)
  Array<double> tx, ty, tz;  // torque [N m] (recomputed every step)
  Array<double> radius;      // [m]
  Array<double> mass;        // [kg]
  Array<double> inertia;     // moment of inertia 2/5 m r^2 [kg m^2]

  std::size_t size() const { return id.size(); }

  // Appends one particle of density rho [kg/m^3]; returns its index.
  std::size_t add(std::int64_t pid, Vec3 pos, Vec3 vel, Vec3 omega, double r, double rho);

  void set_radius(std::size_t i, double r, double rho);
  Vec3 position(std::size_t i) const { return {x[i], y[i], z[i]}; }
  Vec3 velocity(std::size_t i) const { return {vx[i], vy[i], vz[i]}; }
  Vec3 omega(std::size_t i) const { return {wx[i], wy[i], wz[i]}; }
  void zero_forces();
  // Keeps grain i where keep[i] != 0, in order.
  void compact(const std::vector<std::uint8_t>& keep);
  // Re-orders every array: the grain at old_of_new[k] goes to place k (a permutation).
  void permute(const std::vector<std::uint32_t>& old_of_new);
};

}  // namespace siloflow::sim
