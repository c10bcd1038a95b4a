#pragma once
// Grain states and checkpoints on disk.
//
// State files (initial state, end state, every K steps) hold one row per grain
// with the columns  x y z vx vy vz wx wy wz d  (SI: m, m/s, rad/s, m) and, when
// written by siloflow, an `id` column:
//   .csv            a header line naming the columns (any order; `id` optional),
//                   or no header and exactly those ten columns in that order;
//                   '#' starts a comment line.
//   .h5 / .hdf5     one 1-D float64 dataset per column at the root (`id`: int64).
// Masses and inertias follow from d and the grain density given to read_state.
//
// Checkpoints (HDF5) hold the full Simulation::State (grains with forces,
// neighbour list with contact history, wall history, RNG, counters, time, step)
// and the DriverState, and are written to PATH.tmp then renamed, so a run killed
// while writing leaves the previous checkpoint intact. Layout: docs/checkpoint.md.
//
// Errors (missing file, bad row, wrong column count, non-finite value) throw
// std::runtime_error naming the file and, for CSV, the line number.
#include <string>

#include "siloflow/sim/driver.hpp"
#include "siloflow/sim/particles.hpp"

namespace siloflow::sim::io {

Particles read_state(const std::string& path, double density);
void write_state(const std::string& path, const Particles& grains);

void write_checkpoint(const std::string& path, const Checkpoint& checkpoint);
Checkpoint read_checkpoint(const std::string& path);

// Legacy VTK (ASCII POLYDATA) of the grains: points, with point data id,
// velocity (vector), omega (vector), diameter — opens in ParaView (use the
// Glyph filter with "diameter" as the scale array to see spheres).
void write_vtk(const std::string& path, const Particles& grains, double time);

}  // namespace siloflow::sim::io
