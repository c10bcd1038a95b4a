#include "siloflow/sim/state_io.hpp"

#include <stdexcept>

namespace siloflow::sim::io {
void write_vtk(const std::string& path, const Particles&, double) { throw std::runtime_error(path + ": VTK not built yet"); }
}  // namespace siloflow::sim::io
