#include "siloflow/study/plate_stl.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "siloflow/common/atomic_file.hpp"

namespace siloflow::study {

double hole_vertex_radius(double R, int sides) {
  const double n = sides;
  return R * std::sqrt(2.0 * std::numbers::pi / (n * std::sin(2.0 * std::numbers::pi / n)));
}

std::vector<Triangle> plate_triangles(double R, double r_out, int sides) {
  if (!(R > 0 && r_out > hole_vertex_radius(R, std::max(sides, 8)) && std::isfinite(r_out)))
    throw std::invalid_argument(
        fmt::format("plate: aperture radius {} m and outer radius {} m: need 0 < R < outer radius", R, r_out));
  if (sides < 8) throw std::invalid_argument(fmt::format("plate: {} sides: need at least 8", sides));
  std::vector<double> rings{hole_vertex_radius(R, sides)};
  const double dphi = 2.0 * std::numbers::pi / sides;
  while (rings.back() < r_out)
    rings.push_back(std::min(rings.back() + std::max(2.5 * rings.back() * dphi, 0.3 * R), r_out));
  std::vector<Triangle> t;
  for (std::size_t k = 0; k + 1 < rings.size(); ++k)
    for (int i = 0; i < sides; ++i) {
      const double c0 = std::cos(i * dphi), s0 = std::sin(i * dphi);
      const double c1 = std::cos((i + 1) * dphi), s1 = std::sin((i + 1) * dphi);
      const double r0 = rings[k], r1 = rings[k + 1];
      const std::array<double, 3> a{r0 * c0, r0 * s0, 0}, b{r1 * c0, r1 * s0, 0}, c{r1 * c1, r1 * s1, 0},
          e{r0 * c1, r0 * s1, 0};
      t.push_back({a, b, c});
      t.push_back({a, c, e});
    }
  return t;
}

void write_plate_stl(const std::filesystem::path& path, double R, double r_out, int sides) {
  std::string o = "solid plate\n";
  for (const auto& tri : plate_triangles(R, r_out, sides)) {
    o += "  facet normal 0 0 1\n    outer loop\n";
    for (const auto& v : tri) o += fmt::format("      vertex {:.12e} {:.12e} {:.12e}\n", v[0], v[1], v[2]);
    o += "    endloop\n  endfacet\n";
  }
  o += "endsolid plate\n";
  common::write_text_atomically(path, o);
}

}  // namespace siloflow::study
