// Legacy VTK, ASCII, POLYDATA (VTK file formats, "Simple Legacy Formats"):
//
//   # vtk DataFile Version 3.0
//   <title line>
//   ASCII
//   DATASET POLYDATA
//   FIELD FieldData 1            dataset field data: the simulated time [s]
//   TIME 1 1 double
//   <t>
//   POINTS n double              the grain centres [m]
//   VERTICES n 2n                one vertex cell per grain: "1 i"
//   POINT_DATA n
//   SCALARS diameter double 1    [m]; the active scalars (Glyph scales by them)
//   LOOKUP_TABLE default
//   VECTORS velocity double      [m/s]; the active vectors
//   FIELD FieldData 2
//   id 1 n int
//   omega 3 n double             [rad/s]
//
// A VTK reader loads only the first SCALARS and the first VECTORS block unless
// told to read them all (vtkDataReader::ReadAllScalarsOn), while FIELD arrays
// are always loaded: so id and omega go in a FIELD and every reader sees all
// four arrays. Version 3.0 is the cell layout every VTK reader knows (5.x
// changed it to OFFSETS / CONNECTIVITY). Without grains only the header, the
// time and "POINTS 0 double" are written.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <stdexcept>

#include "siloflow/sim/state_io.hpp"

namespace siloflow::sim::io {

void write_vtk(const std::string& path, const Particles& grains, double time) {
  const std::size_t n = grains.size();
  for (const std::int64_t id : grains.id)
    if (id < std::numeric_limits<int>::min() || id > std::numeric_limits<int>::max())
      throw std::runtime_error(path + ": grain id " + std::to_string(id) + " does not fit the VTK int array");

  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "w"), &std::fclose);
  if (!file) throw std::runtime_error(path + ": cannot open for writing: " + std::strerror(errno));
  std::FILE* f = file.get();
  std::fprintf(f, "# vtk DataFile Version 3.0\n");
  std::fprintf(f, "siloflow grains, t = %.17g s\n", time);
  std::fprintf(f, "ASCII\nDATASET POLYDATA\n");
  std::fprintf(f, "FIELD FieldData 1\nTIME 1 1 double\n%.17g\n", time);
  std::fprintf(f, "POINTS %zu double\n", n);
  for (std::size_t i = 0; i < n; ++i) std::fprintf(f, "%.17g %.17g %.17g\n", grains.x[i], grains.y[i], grains.z[i]);
  if (n > 0) {
    std::fprintf(f, "VERTICES %zu %zu\n", n, 2 * n);
    for (std::size_t i = 0; i < n; ++i) std::fprintf(f, "1 %zu\n", i);
    std::fprintf(f, "POINT_DATA %zu\n", n);
    std::fprintf(f, "SCALARS diameter double 1\nLOOKUP_TABLE default\n");
    for (std::size_t i = 0; i < n; ++i) std::fprintf(f, "%.17g\n", 2.0 * grains.radius[i]);
    std::fprintf(f, "VECTORS velocity double\n");
    for (std::size_t i = 0; i < n; ++i)
      std::fprintf(f, "%.17g %.17g %.17g\n", grains.vx[i], grains.vy[i], grains.vz[i]);
    std::fprintf(f, "FIELD FieldData 2\nid 1 %zu int\n", n);
    for (std::size_t i = 0; i < n; ++i) std::fprintf(f, "%d\n", static_cast<int>(grains.id[i]));
    std::fprintf(f, "omega 3 %zu double\n", n);
    for (std::size_t i = 0; i < n; ++i)
      std::fprintf(f, "%.17g %.17g %.17g\n", grains.wx[i], grains.wy[i], grains.wz[i]);
  }
  if (std::fflush(f) != 0 || std::ferror(f)) throw std::runtime_error(path + ": write error: " + std::strerror(errno));
}

}  // namespace siloflow::sim::io
