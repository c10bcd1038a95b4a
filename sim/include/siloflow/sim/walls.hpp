#pragma once
// Walls as analytic primitives (no triangle mesh).
//
// Silo (z = height above the aperture plane, rho = horizontal distance from the
// axis: sqrt(x^2 + y^2) in 3D, |x| in 2D):
//   bottom  the plane z = 0 (zero thickness), pierced by the aperture rho < R when
//           it is open. A grain whose centre is over the hole (rho < R) touches
//           the rim instead: the circle rho = R, z = 0 (3D) or the two edges
//           x = +-R, z = 0 (2D); the contact point is the rim point nearest the
//           centre. Plane and rim share one history slot, so a grain rolling over
//           the edge keeps its tangential history.
//   side    the cylinder rho = H (3D) or the planes x = -H and x = +H (2D).
// Floor: the infinite plane z = 0. None: no walls.
//
// Each contact is reported as (slot, delta, n) with n the unit normal from the
// wall contact point to the grain centre and delta = r - distance > 0; the force
// comes from the same contact law as grain pairs with R* = r, m* = m.
#include <cmath>

#include "siloflow/sim/spec.hpp"
#include "siloflow/sim/vec3.hpp"

namespace siloflow::sim {

struct Walls {
  static constexpr int kSlots = 3;  // 0: bottom (plane or rim), 1 and 2: side walls
  enum Slot { bottom = 0, side_a = 1, side_b = 2 };

  GeometryKind kind = GeometryKind::none;
  int dim = 3;
  double H = 0.0;  // silo radius / half-width [m]
  double R = 0.0;  // aperture radius / half-width [m]
  bool aperture_open = false;

  // The walls of a spec's geometry (silo radius H, aperture radius R in metres).
  static Walls of(const SimSpec& spec, bool aperture_open) {
    return {spec.geometry.kind, spec.geometry.dim, spec.silo_radius(), spec.aperture_radius(), aperture_open};
  }

  // Calls f(slot, delta, n) for every wall the sphere (p, r) overlaps.
  template <class F> void for_each_contact(const Vec3& p, double r, F&& f) const {
    if (kind == GeometryKind::none) return;
    if (kind == GeometryKind::floor) {
      if (std::fabs(p.z) < r) f(bottom, r - std::fabs(p.z), Vec3{0, 0, p.z >= 0 ? 1.0 : -1.0});
      return;
    }
    // most grains touch no wall: decide that without a square root
    const double rho2 = dim == 3 ? p.x * p.x + p.y * p.y : p.x * p.x;
    if (std::fabs(p.z) < r) {
      if (!aperture_open || rho2 >= R * R) {
        f(bottom, r - std::fabs(p.z), Vec3{0, 0, p.z >= 0 ? 1.0 : -1.0});
      } else if (rho2 > 0.0) {
        // nearest rim point: radius R in the grain's horizontal direction, z = 0
        const double rho = std::sqrt(rho2);
        const Vec3 rim = dim == 3 ? Vec3{R * p.x / rho, R * p.y / rho, 0.0} : Vec3{p.x > 0 ? R : -R, 0.0, 0.0};
        const Vec3 d = p - rim;
        const double dist2 = dot(d, d);
        if (dist2 < r * r) {
          const double dist = std::sqrt(dist2);
          f(bottom, r - dist, d * (1.0 / dist));
        }
      }
    }
    const double inner = H - r;  // side contact when rho > H - r
    if (rho2 <= inner * inner) return;
    if (dim == 3) {
      // rho2 > inner^2 does not make r - (H - rho) > 0 once rounded: a grain touching the
      // wall exactly (a deposited packing) would get a negative overlap, and sqrt(delta) a NaN
      const double rho = std::sqrt(rho2), delta = r - (H - rho);
      if (rho > 0.0 && delta > 0.0) f(side_a, delta, Vec3{-p.x / rho, -p.y / rho, 0.0});
    } else {
      if (p.x + H < r) f(side_a, r - (p.x + H), Vec3{1.0, 0, 0});
      if (H - p.x < r) f(side_b, r - (H - p.x), Vec3{-1.0, 0, 0});
    }
  }

  // True when the sphere (p, r) grown by `margin` reaches a wall, i.e. when it may
  // touch one before it has moved `margin`. A grain for which this is false has no
  // wall contact until then, so the wall loop may skip it (the simulation asks at
  // every list build with margin = skin: grains move less than skin / 2 between
  // builds). The bottom is the band |z| < r + margin, the plate and the aperture's
  // rim alike (a grain touches either only with |z| < r).
  bool near(const Vec3& p, double r, double margin) const {
    if (kind == GeometryKind::none) return false;
    const double reach = r + margin;
    if (std::fabs(p.z) < reach) return true;
    if (kind == GeometryKind::floor) return false;
    const double inner = H - reach;
    if (inner <= 0.0) return true;
    return dim == 3 ? p.x * p.x + p.y * p.y > inner * inner : std::fabs(p.x) > inner;
  }

  // True when a centre lies beyond a wall by more than `tolerance` (tests: no
  // grain is ever found outside the walls). Valid for grains still in the silo:
  // a grain that left through the aperture may drift below the plate at rho > R,
  // which this cannot tell from one that went through the plate (the tests also
  // check that every crossing of z = 0 happens at rho < R).
  bool outside(const Vec3& p, double tolerance) const {
    if (kind != GeometryKind::silo) return false;
    const double rho = dim == 3 ? std::sqrt(p.x * p.x + p.y * p.y) : std::fabs(p.x);
    if (rho > H + tolerance) return true;
    if (p.z < -tolerance && !(aperture_open && rho < R + tolerance)) return true;
    return false;
  }
};

}  // namespace siloflow::sim
