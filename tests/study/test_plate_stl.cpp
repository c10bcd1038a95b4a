// The plate with the hole that a study writes for an external engine's mesh wall
// (study/plate_stl.hpp), against geometry: the hole's area is pi R^2, the annulus
// covers the outer polygon less the hole with no gap or overlap, every normal is +z,
// and the STL file holds the same triangles.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>

#include "siloflow/study/plate_stl.hpp"

namespace {

using siloflow::study::hole_vertex_radius;
using siloflow::study::plate_triangles;

double signed_area_z(const siloflow::study::Triangle& t) {
  const double ux = t[1][0] - t[0][0], uy = t[1][1] - t[0][1];
  const double vx = t[2][0] - t[0][0], vy = t[2][1] - t[0][1];
  return 0.5 * (ux * vy - uy * vx);
}

double polygon_area(double r, int n) { return 0.5 * n * r * r * std::sin(2.0 * std::numbers::pi / n); }

TEST(PlateStl, HoleHasTheCirclesAreaAndTheAnnulusHasNoGap) {
  for (int sides : {12, 48, 96}) {
    const double R = 3e-3, r_out = 10.5e-3;
    const double rh = hole_vertex_radius(R, sides);
    EXPECT_NEAR(polygon_area(rh, sides) / (std::numbers::pi * R * R), 1.0, 1e-12) << sides << " sides";
    double area = 0, r_min = 1e9, r_max = 0;
    for (const auto& t : plate_triangles(R, r_out, sides)) {
      const double a = signed_area_z(t);
      EXPECT_GT(a, 0.0) << "a triangle faces down (clockwise seen from +z)";
      area += a;
      for (const auto& v : t) {
        EXPECT_EQ(v[2], 0.0);
        const double r = std::hypot(v[0], v[1]);
        r_min = std::min(r_min, r);
        r_max = std::max(r_max, r);
      }
    }
    EXPECT_NEAR(r_min / rh, 1.0, 1e-12);
    EXPECT_NEAR(r_max / r_out, 1.0, 1e-12);
    // the triangles tile the outer polygon less the hole exactly (positive areas: no overlap)
    EXPECT_NEAR(area / (polygon_area(r_out, sides) - std::numbers::pi * R * R), 1.0, 1e-12) << sides << " sides";
  }
  EXPECT_NEAR(hole_vertex_radius(1.0, 48), 1.001429, 1e-6);  // bench/liggghts/gen_plate.py's
}

TEST(PlateStl, FileHoldsTheTrianglesAndBadRadiiAreRefused) {
  const auto path = std::filesystem::temp_directory_path() / "siloflow-test-plate.stl";
  siloflow::study::write_plate_stl(path, 4e-3, 10.5e-3);
  std::ifstream in(path);
  std::string line;
  int facets = 0, vertices = 0;
  double x, y, z;
  while (std::getline(in, line)) {
    std::istringstream w(line);
    std::string word;
    w >> word;
    if (word == "facet") ++facets;
    if (word == "vertex" && (w >> x >> y >> z)) ++vertices;
  }
  EXPECT_EQ(facets, static_cast<int>(plate_triangles(4e-3, 10.5e-3).size()));
  EXPECT_EQ(vertices, 3 * facets);
  std::filesystem::remove(path);
  EXPECT_THROW(plate_triangles(0.0, 1e-2), std::invalid_argument);
  EXPECT_THROW(plate_triangles(1e-2, 1e-2), std::invalid_argument);
  EXPECT_THROW(plate_triangles(1e-3, 1e-2, 4), std::invalid_argument);
}

}  // namespace
