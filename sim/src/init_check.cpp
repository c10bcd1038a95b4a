#include "siloflow/sim/init_check.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <unordered_map>
#include <vector>

#include "siloflow/sim/walls.hpp"

namespace siloflow::sim {
namespace {

std::string grain(const Particles& p, std::size_t i) {
  return fmt::format("grain id {} (row {}, at x = {:.6g}, y = {:.6g}, z = {:.6g} m, d = {:.6g} m)", p.id[i], i + 1,
                     p.x[i], p.y[i], p.z[i], 2 * p.radius[i]);
}

[[noreturn]] void refuse(const std::string& path, const std::string& what) {
  throw std::invalid_argument(path + ": " + what);
}

}  // namespace

void check_initial_state(const SimSpec& spec, const Particles& p, const std::string& path, bool aperture_open) {
  const std::size_t n = p.size();
  if (n == 0) refuse(path, "holds no grains (at least one is needed)");
  const double tol = spec.io.init_max_overlap;
  const std::string allow = fmt::format("io.init_max_overlap = {:g} of a diameter; raise it to accept more", tol);
  const double d = spec.particles.diameter;
  // every number finite, every grain of a positive size and inside the silo's bounds: a
  // grain beyond the side wall does not touch it, so the wall test below would pass it.
  // Below the plate, grains that left a flowing silo (another code's state holds them
  // down to its box, LIGGGHTS's reference input 5 d) are re-inserted at the first step;
  // further than 10 d below the exit is no silo's state.
  const double H = spec.silo_radius(), zmax = 1e5 * d, zmin = -(spec.run.exit_depth_d + 10.0) * d;
  for (std::size_t i = 0; i < n; ++i) {
    for (const double v : {p.x[i], p.y[i], p.z[i], p.vx[i], p.vy[i], p.vz[i], p.wx[i], p.wy[i], p.wz[i]})
      if (!std::isfinite(v)) refuse(path, grain(p, i) + ": a position or velocity that is not a finite number");
    if (!(p.radius[i] > 0.0 && p.radius[i] < 0.5)) refuse(path, grain(p, i) + ": its diameter must be > 0 and < 1 m");
    if (!(p.mass[i] > 0.0 && std::isfinite(p.mass[i]))) refuse(path, grain(p, i) + ": its mass must be > 0");
    if (spec.geometry.kind == GeometryKind::silo) {
      const double r = spec.geometry.dim == 2 ? std::fabs(p.x[i]) : std::hypot(p.x[i], p.y[i]);
      if (r > H + p.radius[i])  // (closer, it overlaps the wall: refused below, with the tolerance)
        refuse(path, fmt::format("{}: outside the silo (its centre {:.3g} m from the axis, geometry.silo_radius_d "
                                 "= {:g} puts the wall at {:.3g} m)",
                                 grain(p, i), r, spec.geometry.silo_radius_d, H));
      if (p.z[i] > zmax || p.z[i] < zmin)
        refuse(path, fmt::format("{}: its height must be within [{:.3g}, {:.3g}] m (below: run.exit_depth_d + 10 "
                                 "diameters; above: 1e5 diameters)",
                                 grain(p, i), zmin, zmax));
    }
  }
  if (spec.geometry.dim == 2)
    for (std::size_t i = 0; i < n; ++i)
      if (std::fabs(p.y[i]) > 1e-6 * d)
        refuse(path, grain(p, i) + ": not in the plane y = 0 of a 2D run (geometry.dim = 2)");
  Walls walls = Walls::of(spec, aperture_open);
  for (std::size_t i = 0; i < n; ++i)
    walls.for_each_contact(p.position(i), p.radius[i], [&](int slot, double delta, const Vec3&) {
      if (delta > tol * 2 * p.radius[i])
        refuse(path, fmt::format("{} overlaps the {} by {:.3g} of its diameter ({})", grain(p, i),
                                 slot == Walls::bottom ? "bottom" : "side wall", delta / (2 * p.radius[i]), allow));
    });
  // pairs: a grid of cells one largest diameter wide, each grain against its own and the
  // neighbouring cells (a hash of the cell coordinates: the state may extend anywhere)
  const double cell = 2 * *std::max_element(p.radius.begin(), p.radius.end());
  auto key = [](std::int64_t a, std::int64_t b, std::int64_t c) {
    return (static_cast<std::uint64_t>(a) * 73856093u) ^ (static_cast<std::uint64_t>(b) * 19349663u) ^
           (static_cast<std::uint64_t>(c) * 83492791u);
  };
  auto coord = [&](double v) { return static_cast<std::int64_t>(std::floor(v / cell)); };
  std::unordered_multimap<std::uint64_t, std::size_t> cells;
  cells.reserve(n);
  for (std::size_t i = 0; i < n; ++i) cells.emplace(key(coord(p.x[i]), coord(p.y[i]), coord(p.z[i])), i);
  for (std::size_t i = 0; i < n; ++i) {
    const std::int64_t cx = coord(p.x[i]), cy = coord(p.y[i]), cz = coord(p.z[i]);
    for (std::int64_t a = cx - 1; a <= cx + 1; ++a)
      for (std::int64_t b = cy - 1; b <= cy + 1; ++b)
        for (std::int64_t c = cz - 1; c <= cz + 1; ++c) {
          const auto [lo, hi] = cells.equal_range(key(a, b, c));
          for (auto it = lo; it != hi; ++it) {
            const std::size_t j = it->second;
            if (j <= i) continue;
            const double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j], dz = p.z[i] - p.z[j];
            const double delta = p.radius[i] + p.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
            const double smaller = 2 * std::min(p.radius[i], p.radius[j]);
            if (delta > tol * smaller)
              refuse(path, fmt::format("{} and {} overlap by {:.3g} of the smaller diameter ({})", grain(p, i),
                                       grain(p, j), delta / smaller, allow));
          }
        }
  }
}

}  // namespace siloflow::sim
