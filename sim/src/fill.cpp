#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "siloflow/sim/driver.hpp"

namespace siloflow::sim {

Particles fill_silo(const SimSpec& s, std::mt19937_64& rng) {
  if (s.geometry.kind != GeometryKind::silo)
    throw std::invalid_argument("geometry.kind: the fill needs a silo; give io.init_file for floor or none");
  const double d = s.particles.diameter;
  const double p = s.particles.polydispersity;
  const double d_max = d * (1.0 + p);
  const double a = 1.1 * d_max;        // lattice spacing: no overlap even with jitter
  const double jitter = 0.04 * d_max;  // +- jitter per coordinate
  const double H = s.silo_radius();
  const double reach = H - 0.5 * d_max - jitter - 1e-3 * d;  // farthest centre from the axis
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double v_kick = 0.05 * std::sqrt(std::max(s.run.gravity, 1.0) * d);

  // the sites of one layer
  std::vector<std::pair<double, double>> sites;
  const int m = static_cast<int>(std::floor(reach / a));
  if (s.geometry.dim == 3) {
    for (int ix = -m; ix <= m; ++ix)
      for (int iy = -m; iy <= m; ++iy)
        if (std::hypot(ix * a, iy * a) <= reach) sites.emplace_back(ix * a, iy * a);
  } else {
    for (int ix = -m; ix <= m; ++ix) sites.emplace_back(ix * a, 0.0);
  }
  if (sites.empty()) throw std::invalid_argument("geometry.silo_radius_d: silo too narrow for one grain");

  Particles g;
  const std::int64_t n = s.particles.count;
  for (std::int64_t k = 0; k < n; ++k) {
    const std::size_t layer = static_cast<std::size_t>(k) / sites.size();
    const auto [sx, sy] = sites[static_cast<std::size_t>(k) % sites.size()];
    const double dk = d * (1.0 + p * u(rng));
    const bool q2 = s.geometry.dim == 2;
    const Vec3 pos{sx + jitter * u(rng), q2 ? 0.0 : sy + jitter * u(rng),
                   0.5 * d_max + jitter + 1e-3 * d + layer * a + jitter * u(rng)};
    const Vec3 vel{v_kick * u(rng), q2 ? 0.0 : v_kick * u(rng), v_kick * u(rng)};
    g.add(k, pos, vel, Vec3{}, 0.5 * dk, s.material.particle.density);
  }
  return g;
}

}  // namespace siloflow::sim
