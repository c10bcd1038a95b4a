#pragma once
// A checkpoint: the whole state of a run, to continue it bit for bit (HDF5; layout
// in docs/checkpoint.md). Written to PATH.tmp, flushed to disk and renamed over
// PATH, so a run killed while writing leaves the previous checkpoint intact.
// Errors throw std::runtime_error naming the file and what is wrong.
#include <string>

#include "siloflow/sim/driver_state.hpp"
#include "siloflow/sim/simulation.hpp"

namespace siloflow::sim {

struct Checkpoint {
  Simulation::State sim;
  DriverState driver;
  std::string spec_toml;  // the spec of the run that wrote it (for the record)
};

namespace io {
void write_checkpoint(const std::string& path, const Checkpoint& checkpoint);
Checkpoint read_checkpoint(const std::string& path);
}  // namespace io

}  // namespace siloflow::sim
