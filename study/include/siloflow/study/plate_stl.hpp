#pragma once
// The bottom plate of a 3D silo with its circular hole, as the triangle mesh an
// external engine's mesh wall reads (LIGGGHTS `fix mesh/surface file plate.stl`; LAMMPS
// has no mesh walls, see docs/external-engines.md). A study with an external engine
// writes one per run (its radius), passed to the input as `-var plate FILE`.
//
// The plate lies in z = 0: an annulus from the hole out to r_out (beyond the side
// wall, so no grain reaches its outer edge). The hole is a regular polygon of `sides`
// vertices at radius R sqrt(2 pi / (sides sin(2 pi / sides))), so that its area is the
// circle's, pi R^2 (for 48 sides: vertices at 1.001429 R, mid-edges at 0.999288 R); the
// outer edge is the polygon of the same sides at r_out. Between them the annulus is cut
// into rings of `sides` quads (two triangles each), near-square close to the hole and
// coarser outwards. Every triangle is counter-clockwise seen from +z: normals point up,
// towards the grains. The same mesh as bench/liggghts/gen_plate.py, hole area-matched.
#include <array>
#include <filesystem>
#include <vector>

namespace siloflow::study {

using Triangle = std::array<std::array<double, 3>, 3>;

// Throws std::invalid_argument unless 0 < R < r_out and sides >= 8.
std::vector<Triangle> plate_triangles(double R, double r_out, int sides = 48);
// The radius of the hole's vertices (its area is pi R^2).
double hole_vertex_radius(double R, int sides = 48);
// Writes the plate as ASCII STL in metres (atomically: a reader never sees half a file).
void write_plate_stl(const std::filesystem::path& path, double R, double r_out, int sides = 48);

}  // namespace siloflow::study
