#include "siloflow/sim/particles.hpp"

#include <algorithm>
#include <numbers>

#include "siloflow/sim/morton.hpp"

namespace siloflow::sim {

std::size_t Particles::add(std::int64_t pid, Vec3 pos, Vec3 vel, Vec3 om, double r, double rho) {
  id.push_back(pid);
  x.push_back(pos.x);
  y.push_back(pos.y);
  z.push_back(pos.z);
  vx.push_back(vel.x);
  vy.push_back(vel.y);
  vz.push_back(vel.z);
  wx.push_back(om.x);
  wy.push_back(om.y);
  wz.push_back(om.z);
  fx.push_back(0);
  fy.push_back(0);
  fz.push_back(0);
  tx.push_back(0);
  ty.push_back(0);
  tz.push_back(0);
  radius.push_back(0);
  mass.push_back(0);
  inertia.push_back(0);
  set_radius(id.size() - 1, r, rho);
  return id.size() - 1;
}

void Particles::set_radius(std::size_t i, double r, double rho) {
  radius[i] = r;
  mass[i] = rho * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  inertia[i] = 0.4 * mass[i] * r * r;
}

void Particles::zero_forces() {
  std::fill(fx.begin(), fx.end(), 0.0);
  std::fill(fy.begin(), fy.end(), 0.0);
  std::fill(fz.begin(), fz.end(), 0.0);
  std::fill(tx.begin(), tx.end(), 0.0);
  std::fill(ty.begin(), ty.end(), 0.0);
  std::fill(tz.begin(), tz.end(), 0.0);
}

namespace {
template <class T, class A> void compact_array(std::vector<T, A>& v, const std::vector<std::uint8_t>& keep) {
  std::size_t w = 0;
  for (std::size_t i = 0; i < v.size(); ++i)
    if (keep[i]) v[w++] = v[i];
  v.resize(w);
}
}  // namespace

void Particles::compact(const std::vector<std::uint8_t>& keep) {
  compact_array(id, keep);
  for (auto* a : {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz, &radius, &mass, &inertia})
    compact_array(*a, keep);
}

void Particles::permute(const std::vector<std::uint32_t>& old_of_new) {
  apply_order(id, old_of_new);
  for (auto* a : {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz, &radius, &mass, &inertia})
    apply_order(*a, old_of_new);
}

}  // namespace siloflow::sim
