#include "siloflow/sim/state_io.hpp"

#include <stdexcept>

namespace siloflow::sim::io {
// Placeholder while the implementation is being written.
Particles read_state(const std::string& path, double) { throw std::runtime_error(path + ": state I/O not built yet"); }
void write_state(const std::string& path, const Particles&) { throw std::runtime_error(path + ": state I/O not built yet"); }
void write_checkpoint(const std::string& path, const Checkpoint&) { throw std::runtime_error(path + ": checkpoints not built yet"); }
Checkpoint read_checkpoint(const std::string& path) { throw std::runtime_error(path + ": checkpoints not built yet"); }
}  // namespace siloflow::sim::io
