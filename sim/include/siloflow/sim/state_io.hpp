#pragma once
// Grain states and checkpoints on disk.
//
// State files (initial state, end state, every K steps) hold one row per grain
// with the columns  x y z vx vy vz wx wy wz d  (SI: m, m/s, rad/s, m) and, when
// written by siloflow, an `id` column (without one, ids are 0..N-1 in file order):
//   .csv            a header line naming the columns (any order; `id` optional),
//                   or no header and exactly those ten columns in that order
//                   (the first line is a header when it starts with a letter
//                   and is not a number); '#' starts a comment line, blank
//                   lines are skipped. Written with %.17g: values round-trip exactly.
//   .h5 / .hdf5     one 1-D float64 dataset per column at the root (`id`: int64).
// Masses and inertias follow from d and the grain density given to read_state.
// The format follows the extension; any other extension is an error.
//
// Checkpoints (HDF5) hold the full Simulation::State (grains with forces,
// neighbour list with contact history, wall history, RNG, counters, time, step)
// and the DriverState, doubles as float64, so a restored Simulation continues
// bit for bit. Checkpoints and state files are written to PATH.tmp, flushed to
// disk, then renamed over PATH, so a run killed while writing leaves the
// previous file intact. Layout: docs/checkpoint.md.
//
// Errors throw std::runtime_error naming the file and what is wrong: missing
// file, not HDF5, missing dataset or column, unknown header column, wrong
// column count or dataset length, unparsable number, non-finite value, d <= 0,
// an id given twice; for CSV also the line number ("grains.csv:7: ...").
#include <string>

#include "siloflow/sim/checkpoint.hpp"  // write_checkpoint, read_checkpoint
#include "siloflow/sim/particles.hpp"

namespace siloflow::sim::io {

Particles read_state(const std::string& path, double density);
void write_state(const std::string& path, const Particles& grains);

// Legacy VTK (ASCII POLYDATA) of the grains: one vertex per grain with point
// data diameter (the active scalars), velocity (the active vectors), id and
// omega, and the time as field data TIME (layout: vtk.cpp). Opens in ParaView:
// a Glyph filter of spheres scaled by "diameter" (factor 1) shows the grains.
void write_vtk(const std::string& path, const Particles& grains, double time);

}  // namespace siloflow::sim::io
