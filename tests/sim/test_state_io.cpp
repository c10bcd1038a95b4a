// Grain state files, checkpoints and VTK output (state_io.hpp), and the restart
// contract of simulation.hpp / driver.hpp: a run stopped at a checkpoint and
// continued from it matches the uninterrupted run bit for bit.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <spdlog/logger.h>
#include <sys/wait.h>
#include <unistd.h>

#include <bit>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "siloflow/sim/driver.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/spec.hpp"
#include "siloflow/sim/state_io.hpp"
#include "support/temp_dir.hpp"

namespace siloflow::sim {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------
// Support

using test::TempDir;

void write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The message of the std::runtime_error that f throws ("" and a failure if none).
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::runtime_error& e) { return e.what(); }
  ADD_FAILURE() << "no std::runtime_error thrown";
  return {};
}

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// Exact comparison: the bits of doubles, so -0.0 != 0.0 and a NaN equals itself.
std::uint64_t bits(double v) { return std::bit_cast<std::uint64_t>(v); }
std::int64_t bits(std::int64_t v) { return v; }
std::uint32_t bits(std::uint32_t v) { return v; }
std::array<std::uint64_t, 3> bits(const Vec3& v) { return {bits(v.x), bits(v.y), bits(v.z)}; }

std::string show(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}
std::string show(std::int64_t v) { return std::to_string(v); }
std::string show(std::uint32_t v) { return std::to_string(v); }
std::string show(const Vec3& v) { return "(" + show(v.x) + ", " + show(v.y) + ", " + show(v.z) + ")"; }

template <class T, class A>
void expect_same(const std::vector<T, A>& a, const std::vector<T, A>& b, const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what << ": sizes differ";
  std::size_t differing = 0, first = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (bits(a[i]) != bits(b[i]) && differing++ == 0) first = i;
  EXPECT_EQ(differing, 0u) << what << ": " << differing << " of " << a.size() << " differ, first [" << first
                           << "]: " << show(a[first]) << " vs " << show(b[first]);
}

void expect_same(const Particles& a, const Particles& b, const std::string& what) {
  expect_same(a.id, b.id, what + ".id");
  const std::pair<const char*, Array<double> Particles::*> arrays[] = {
      {"x", &Particles::x},           {"y", &Particles::y},       {"z", &Particles::z},
      {"vx", &Particles::vx},         {"vy", &Particles::vy},     {"vz", &Particles::vz},
      {"wx", &Particles::wx},         {"wy", &Particles::wy},     {"wz", &Particles::wz},
      {"fx", &Particles::fx},         {"fy", &Particles::fy},     {"fz", &Particles::fz},
      {"tx", &Particles::tx},         {"ty", &Particles::ty},     {"tz", &Particles::tz},
      {"radius", &Particles::radius}, {"mass", &Particles::mass}, {"inertia", &Particles::inertia}};
  for (const auto& [name, member] : arrays) expect_same(a.*member, b.*member, what + "." + name);
}

void expect_same(const Simulation::State& a, const Simulation::State& b) {
  expect_same(a.grains, b.grains, "grains");
  expect_same(a.wall_xi, b.wall_xi, "wall_xi");
  expect_same(a.list.offsets, b.list.offsets, "list.offsets");
  expect_same(a.list.partner, b.list.partner, "list.partner");
  expect_same(a.list.xi, b.list.xi, "list.xi");
  expect_same(a.list.x0, b.list.x0, "list.x0");
  expect_same(a.list.y0, b.list.y0, "list.y0");
  expect_same(a.list.z0, b.list.z0, "list.z0");
  EXPECT_EQ(a.list.builds, b.list.builds);
  EXPECT_EQ(a.rng, b.rng);
  EXPECT_EQ(bits(a.time), bits(b.time)) << show(a.time) << " vs " << show(b.time);
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.counters.crossed, b.counters.crossed);
  EXPECT_EQ(bits(a.counters.crossed_mass), bits(b.counters.crossed_mass));
  EXPECT_EQ(a.counters.left, b.counters.left);
  EXPECT_EQ(a.counters.reinserted, b.counters.reinserted);
  EXPECT_EQ(a.counters.reinsert_failed, b.counters.reinsert_failed);
  EXPECT_EQ(a.aperture_open, b.aperture_open);
  EXPECT_EQ(a.reinsert, b.reinsert);
}

void expect_same(const DriverState& a, const DriverState& b) {
  EXPECT_EQ(a.phase, b.phase);
  EXPECT_EQ(bits(a.phase_start), bits(b.phase_start));
  EXPECT_EQ(bits(a.open_time), bits(b.open_time));
  EXPECT_EQ(a.open_crossed, b.open_crossed);
  EXPECT_EQ(bits(a.open_crossed_mass), bits(b.open_crossed_mass));
  EXPECT_EQ(a.run_id, b.run_id);
  EXPECT_EQ(a.run_token, b.run_token);
  EXPECT_EQ(a.stream_seq, b.stream_seq);
  EXPECT_EQ(a.snapshots, b.snapshots);
  EXPECT_EQ(a.snap_crossed, b.snap_crossed);
  EXPECT_EQ(bits(a.snap_crossed_mass), bits(b.snap_crossed_mass));
}

template <class A> std::size_t nonzero(const std::vector<Vec3, A>& v) {
  std::size_t n = 0;
  for (const Vec3& a : v) n += a.x != 0.0 || a.y != 0.0 || a.z != 0.0;
  return n;
}

constexpr double kDensity = 2500.0;

// Grains with awkward values: thirds, a subnormal, huge and tiny magnitudes,
// signed zero, ids out of order.
Particles awkward_grains() {
  Particles p;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 25; ++k) {
    const Vec3 x{u(rng) / 3.0, u(rng) * 1e-3, u(rng) * 1e3};
    const Vec3 v{u(rng), 1.0 / 3.0, -0.0};
    const Vec3 w{u(rng) * 1e300, 4.9406564584124654e-324, u(rng) * 1e-300};
    p.add(1000 - 37 * k, x, v, w, 5e-4 * (1.0 + 0.1 * u(rng)), kDensity);
  }
  return p;
}

// A soft 3D silo, 4 d in radius, of 300 grains: with E = 1e6 Pa the time step
// is 2.7e-5 s, so a few thousand steps let the fill fall, collide and pack
// (lists rebuilt, many contacts carrying tangential history) and, with the
// aperture open, grains leave and are re-inserted.
SimSpec small_silo(int threads) {
  SimSpec s;
  s.geometry.kind = GeometryKind::silo;
  s.geometry.dim = 3;
  s.geometry.silo_radius_d = 4.0;
  s.geometry.aperture_radius_d = 1.5;
  s.particles.count = 300;
  s.particles.polydispersity = 0.05;
  s.material.particle.youngs_modulus = 1e6;
  s.material.wall.youngs_modulus = 1e6;
  s.run.threads = threads;
  s.io.progress_seconds = 0.0;
  validate(s);
  return s;
}

Particles silo_fill(const SimSpec& spec) {
  std::mt19937_64 rng(spec.run.seed);
  return fill_silo(spec, rng);
}

// ---------------------------------------------------------------------------
// State files

class StateIoRoundTrip : public ::testing::TestWithParam<std::string> {};

TEST_P(StateIoRoundTrip, KeepsEveryValueExactly) {
  TempDir dir;
  const std::string path = dir.file("grains" + GetParam());
  const Particles p = awkward_grains();
  io::write_state(path, p);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  const Particles q = io::read_state(path, kDensity);
  expect_same(p.id, q.id, "id");
  for (const auto member :
       {&Particles::x, &Particles::y, &Particles::z, &Particles::vx, &Particles::vy, &Particles::vz, &Particles::wx,
        &Particles::wy, &Particles::wz, &Particles::radius, &Particles::mass, &Particles::inertia})
    expect_same(p.*member, q.*member, "a grain array");
}

INSTANTIATE_TEST_SUITE_P(Formats, StateIoRoundTrip, ::testing::Values(".csv", ".h5", ".hdf5"),
                         [](const auto& info) { return info.param.substr(1); });

TEST(StateIoCsv, WritesAHeaderAndFullPrecision) {
  TempDir dir;
  Particles p;
  p.add(3, Vec3{0.1, 0.0, 1.0 / 3.0}, Vec3{}, Vec3{}, 5e-4, kDensity);
  io::write_state(dir.file("g.csv"), p);
  EXPECT_EQ(read_file(dir.file("g.csv")),
            "id,x,y,z,vx,vy,vz,wx,wy,wz,d\n3,0.10000000000000001,0,0.33333333333333331,0,0,0,0,0,0,0.001\n");
}

TEST(StateIoCsv, ReadsTenColumnsWithoutHeader) {
  TempDir dir;
  const std::string path = dir.file("plain.csv");
  write_file(path,
             "# x y z vx vy vz wx wy wz d\r\n"
             "\n"
             "0.5, 0, 1e-3, 0.1, 0, -0.2, 0, 3, 0, 0.001\r\n"
             "   # an indented comment\n"
             "+1.5,2,3,4,5,6,7,8,9,0.002\n");
  const Particles p = io::read_state(path, kDensity);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p.id, (siloflow::sim::Array<std::int64_t>{0, 1}));
  EXPECT_EQ(p.x[0], 0.5);
  EXPECT_EQ(p.z[0], 1e-3);
  EXPECT_EQ(p.vz[0], -0.2);
  EXPECT_EQ(p.wy[0], 3.0);
  EXPECT_EQ(p.x[1], 1.5);
  EXPECT_EQ(p.wz[1], 9.0);
  EXPECT_EQ(p.radius[1], 0.001);
  Particles expected;  // masses and inertias from d and the density
  expected.add(0, Vec3{}, Vec3{}, Vec3{}, 0.001, kDensity);
  EXPECT_EQ(p.mass[1], expected.mass[0]);
  EXPECT_EQ(p.inertia[1], expected.inertia[0]);
}

TEST(StateIoCsv, ReadsHeaderColumnsInAnyOrderWithoutId) {
  TempDir dir;
  const std::string path = dir.file("shuffled.csv");
  write_file(path, "d,wz,wy,wx,vz,vy,vx,z,y,x\n0.001,9,8,7,6,5,4,3,2,1\n");
  const Particles p = io::read_state(path, kDensity);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p.id[0], 0);
  EXPECT_EQ(p.position(0).x, 1.0);
  EXPECT_EQ(p.position(0).z, 3.0);
  EXPECT_EQ(p.velocity(0).x, 4.0);
  EXPECT_EQ(p.omega(0).z, 9.0);
  EXPECT_EQ(p.radius[0], 0.0005);
}

// A malformed file, the line the error names, and what the message says.
struct BadCsv {
  const char* name;
  const char* text;
  int line;
  const char* says;
};

void PrintTo(const BadCsv& c, std::ostream* out) { *out << c.name; }

class StateIoCsvErrors : public ::testing::TestWithParam<BadCsv> {};

TEST_P(StateIoCsvErrors, NameFileLineAndProblem) {
  TempDir dir;
  const std::string path = dir.file("bad.csv");
  write_file(path, GetParam().text);
  const std::string message = error_of([&] { io::read_state(path, kDensity); });
  EXPECT_TRUE(contains(message, path + ":" + std::to_string(GetParam().line) + ": ")) << message;
  EXPECT_TRUE(contains(message, GetParam().says)) << message;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, StateIoCsvErrors,
    ::testing::Values(
        BadCsv{"UnparsableNumber", "# c\n0,0,0,0,0,0,0,0,0,0.001\n0,0,0,0,abc,0,0,0,0,0.001\n", 3,
               "unparsable number \"abc\" in column vy"},
        BadCsv{"WrongColumnCount", "0,0,0,0,0,0,0,0,0,0.001\n0,0,0,0,0,0,0,0,0.001\n", 2,
               "wrong column count: 9, expected 10"},
        BadCsv{"WrongColumnCountWithHeader", "id,x,y,z,vx,vy,vz,wx,wy,wz,d\n1,0,0,0,0,0,0,0,0,0,0.001,7\n", 2,
               "wrong column count: 12, expected 11"},
        BadCsv{"NonFinite", "0,0,0,0,0,0,0,0,nan,0.001\n", 1, "wz = nan: must be finite"},
        BadCsv{"Infinite", "0,0,inf,0,0,0,0,0,0,0.001\n", 1, "z = inf: must be finite"},
        BadCsv{"NonPositiveDiameter", "0,0,0,0,0,0,0,0,0,-0.001\n", 1, "d = -0.001: must be > 0"},
        BadCsv{"UnknownHeaderColumn", "\nid,x,y,z,vx,vy,vz,wx,wy,wz,d,colour\n", 2, "unknown column \"colour\""},
        BadCsv{"MissingRequiredColumn", "id,x,y,z,vx,vy,vz,wx,wy,d\n", 1, "missing required column \"wz\""},
        BadCsv{"ColumnTwice", "x,y,z,vx,vy,vz,wx,wy,wz,d,x\n", 1, "column \"x\" appears twice"},
        BadCsv{"FractionalId", "id,x,y,z,vx,vy,vz,wx,wy,wz,d\n1.5,0,0,0,0,0,0,0,0,0,0.001\n", 2,
               "unparsable integer \"1.5\" in column id"},
        BadCsv{"EmptyField", "0,0,0,0,0,,0,0,0,0.001\n", 1, "unparsable number \"\" in column vz"}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(StateIoCsv, DuplicateIdsAreAnError) {
  TempDir dir;
  const std::string path = dir.file("twice.csv");
  write_file(path, "id,x,y,z,vx,vy,vz,wx,wy,wz,d\n4,0,0,0,0,0,0,0,0,0,0.001\n4,1,0,0,0,0,0,0,0,0,0.001\n");
  const std::string message = error_of([&] { io::read_state(path, kDensity); });
  EXPECT_TRUE(contains(message, path + ": id 4 appears more than once")) << message;
}

TEST(StateIoCsv, MissingFileIsNamed) {
  TempDir dir;
  const std::string path = dir.file("nowhere.csv");
  const std::string message = error_of([&] { io::read_state(path, kDensity); });
  EXPECT_EQ(message, path + ": no such file");
}

TEST(StateIo, UnknownExtensionIsAnError) {
  const std::string message = error_of([] { io::read_state("grains.txt", kDensity); });
  EXPECT_TRUE(contains(message, "grains.txt: unknown state file type \".txt\"")) << message;
  EXPECT_TRUE(contains(error_of([] { io::write_state("grains", Particles{}); }), "grains: unknown state file type"));
}

TEST(StateIo, WriteIntoAMissingDirectoryNamesTheFile) {
  TempDir dir;
  for (const char* ext : {".csv", ".h5"}) {
    const std::string path = dir.file(std::string("no/such/dir/g") + ext);
    const std::string message = error_of([&] { io::write_state(path, awkward_grains()); });
    EXPECT_TRUE(contains(message, path)) << message;
  }
}

// An HDF5 state file made by another program: datasets of float64 at the root.
void write_foreign_h5(const std::string& path, const std::vector<std::pair<std::string, std::vector<double>>>& sets) {
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  for (const auto& [name, values] : sets) {
    const hsize_t n = values.size();
    const hid_t space = H5Screate_simple(1, &n, nullptr);
    const hid_t set = H5Dcreate2(file, name.c_str(), H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    EXPECT_GE(H5Dwrite(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()), 0);
    H5Dclose(set);
    H5Sclose(space);
  }
  H5Fclose(file);
}

std::vector<std::pair<std::string, std::vector<double>>> two_grain_columns() {
  return {{"x", {1, 2}},  {"y", {0, 0}},  {"z", {3, 4}},  {"vx", {0, 0}}, {"vy", {0, 0}},
          {"vz", {0, 0}}, {"wx", {0, 0}}, {"wy", {0, 0}}, {"wz", {0, 0}}, {"d", {1e-3, 2e-3}}};
}

TEST(StateIoHdf5, IdIsOptional) {
  TempDir dir;
  const std::string path = dir.file("foreign.h5");
  write_foreign_h5(path, two_grain_columns());
  const Particles p = io::read_state(path, kDensity);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p.id, (siloflow::sim::Array<std::int64_t>{0, 1}));
  EXPECT_EQ(p.z[1], 4.0);
  EXPECT_EQ(p.radius[1], 1e-3);
}

TEST(StateIoHdf5, ErrorsNameTheFileAndTheDataset) {
  TempDir dir;
  const std::string path = dir.file("bad.h5");
  auto columns = two_grain_columns();
  columns.erase(columns.begin() + 5);  // vz
  write_foreign_h5(path, columns);
  EXPECT_EQ(error_of([&] { io::read_state(path, kDensity); }), path + ": missing dataset /vz");

  columns = two_grain_columns();
  columns[3].second.push_back(0.0);  // vx: three values
  write_foreign_h5(path, columns);
  EXPECT_EQ(error_of([&] { io::read_state(path, kDensity); }), path + ": dataset /vx has 3 values, expected 2");

  columns = two_grain_columns();
  columns[8].second[1] = std::nan("");  // wz of grain 1
  write_foreign_h5(path, columns);
  EXPECT_EQ(error_of([&] { io::read_state(path, kDensity); }),
            path + ": row 1 of the datasets: wz = nan: must be finite");

  write_file(path, "x,y\n");
  EXPECT_EQ(error_of([&] { io::read_state(path, kDensity); }), path + ": not an HDF5 file");
  const std::string missing = dir.file("missing.h5");
  EXPECT_EQ(error_of([&] { io::read_state(missing, kDensity); }), missing + ": no such file");
}

// ---------------------------------------------------------------------------
// VTK

// The file, line by line, as the legacy format (and vtk.cpp's layout) has it;
// checked by hand against VTK 9's vtkPolyDataReader, which loads all four arrays.
TEST(StateIoVtk, WritesLegacyPolyData) {
  TempDir dir;
  const std::string path = dir.file("grains.vtk");
  Particles p;
  p.add(7, Vec3{1, 2, 3}, Vec3{4, 5, 6}, Vec3{7, 8, 9}, 0.5e-3, kDensity);
  p.add(2, Vec3{-1, 0, 0.25}, Vec3{0, 0, -1}, Vec3{0, 1, 0}, 0.25e-3, kDensity);
  io::write_vtk(path, p, 0.125);
  EXPECT_EQ(read_file(path), R"(# vtk DataFile Version 3.0
siloflow grains, t = 0.125 s
ASCII
DATASET POLYDATA
FIELD FieldData 1
TIME 1 1 double
0.125
POINTS 2 double
1 2 3
-1 0 0.25
VERTICES 2 4
1 0
1 1
POINT_DATA 2
SCALARS diameter double 1
LOOKUP_TABLE default
0.001
0.00050000000000000001
VECTORS velocity double
4 5 6
0 0 -1
FIELD FieldData 2
id 1 2 int
7
2
omega 3 2 double
7 8 9
0 1 0
)");
}

TEST(StateIoVtk, WithoutGrainsWritesOnlyTheTimeAndNoPoints) {
  TempDir dir;
  io::write_vtk(dir.file("empty.vtk"), Particles{}, 0.5);
  EXPECT_EQ(read_file(dir.file("empty.vtk")),
            "# vtk DataFile Version 3.0\nsiloflow grains, t = 0.5 s\nASCII\nDATASET POLYDATA\n"
            "FIELD FieldData 1\nTIME 1 1 double\n0.5\nPOINTS 0 double\n");
}

TEST(StateIoVtk, UnwritablePathIsNamed) {
  const std::string path = "/nonexistent-dir/grains.vtk";
  EXPECT_TRUE(contains(error_of([&] { io::write_vtk(path, Particles{}, 0.0); }), path));
}

// ---------------------------------------------------------------------------
// Checkpoints

// Three dozen polydisperse grains stacked in slight overlap on a floor, spinning
// at random, run until their contacts (pairs and floor) carry history.
Simulation heap_on_floor() {
  SimSpec s;
  s.geometry.kind = GeometryKind::floor;
  s.material.particle.youngs_modulus = 1e6;
  s.material.wall.youngs_modulus = 1e6;
  s.run.threads = 1;
  validate(s);
  const double d = s.particles.diameter;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Particles g;
  for (int k = 0; k < 36; ++k) {
    const int ix = k % 4, iy = (k / 4) % 3, iz = k / 12;
    const Vec3 pos{0.995 * d * ix, 0.995 * d * iy, 0.497 * d + 0.995 * d * iz};
    g.add(100 + k, pos, Vec3{0.01 * u(rng), 0.01 * u(rng), 0.0}, Vec3{20 * u(rng), 20 * u(rng), 20 * u(rng)},
          0.5 * d * (1.0 + 0.002 * u(rng)), s.material.particle.density);
  }
  Simulation sim(s, g);
  sim.run_steps(200);
  return sim;
}

TEST(CheckpointFile, RoundTripKeepsEveryField) {
  const Simulation sim = heap_on_floor();
  Checkpoint cp{sim.state(),
                DriverState{Phase::discharge, 0.125, 0.25, 42, 1.5e-3, "run-7", "00c0ffee00c0ffee00c0ffee00c0ffee", 12,
                            11, 40, 1.25e-3},
                to_toml(sim.spec())};
  ASSERT_GT(nonzero(cp.sim.list.xi), 10u) << "the heap should have pair contacts with history";
  ASSERT_GT(nonzero(cp.sim.wall_xi), 3u) << "the heap should touch the floor with history";
  cp.sim.counters = FlowCounters{-7, -1.25e-4, 3, 2, 1};  // arbitrary values, to see each one carried
  cp.sim.aperture_open = true;
  cp.sim.reinsert = true;

  TempDir dir;
  const std::string path = dir.file("heap.h5");
  io::write_checkpoint(path, cp);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  const Checkpoint back = io::read_checkpoint(path);
  expect_same(cp.sim, back.sim);
  expect_same(cp.driver, back.driver);
  EXPECT_EQ(cp.spec_toml, back.spec_toml);
}

// A damaged checkpoint is refused, never read as other numbers: every byte of the file is
// under a checksum (HDF5 1.10 metadata, Fletcher-32 on every dataset) or unused. Flipping
// one byte at a time, at every offset of the first 4 kB (superblock, object headers) and
// at 400 random ones, each read either throws (naming the file) or gives the checkpoint
// exactly (bit flips used to change W silently).
TEST(CheckpointFile, ADamagedCheckpointIsRefusedNotRead) {
  const Simulation sim = heap_on_floor();
  const Checkpoint cp{sim.state(),
                      DriverState{Phase::discharge, 0.125, 0.25, 42, 1.5e-3, "run-7", "token", 12, 11, 40, 1.25e-3},
                      to_toml(sim.spec())};
  TempDir dir;
  const std::string good = dir.file("good.h5"), bad = dir.file("bad.h5");
  io::write_checkpoint(good, cp);
  std::string bytes;
  {
    std::ifstream in(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  ASSERT_GT(bytes.size(), 8000u);
  std::vector<std::size_t> offsets;
  for (std::size_t i = 0; i < 4096; ++i) offsets.push_back(i);
  std::mt19937_64 rng(3);
  for (int k = 0; k < 400; ++k) offsets.push_back(4096 + rng() % (bytes.size() - 4096));
  int refused = 0, same = 0;
  for (const std::size_t at : offsets) {
    std::string damaged = bytes;
    damaged[at] = static_cast<char>(damaged[at] ^ 0x10);
    {
      std::ofstream out(bad, std::ios::binary | std::ios::trunc);
      out << damaged;
    }
    Checkpoint back;
    try {
      back = io::read_checkpoint(bad);
    } catch (const std::runtime_error& e) {
      ++refused;
      ASSERT_TRUE(contains(e.what(), bad)) << e.what();
      continue;
    }
    ++same;
    SCOPED_TRACE("a flipped byte at offset " + std::to_string(at) + " was read");
    expect_same(cp.sim, back.sim);
    expect_same(cp.driver, back.driver);
    ASSERT_EQ(cp.spec_toml, back.spec_toml);
    if (HasFailure()) break;
  }
  EXPECT_GT(refused, 1000) << same << " flips read back unchanged";
  std::printf("damaged checkpoint: %d of %zu flips refused, %d read back unchanged (%zu bytes)\n", refused,
              offsets.size(), same, bytes.size());
}

TEST(CheckpointFile, EmptyStateRoundTrips) {
  SimSpec s;
  s.geometry.kind = GeometryKind::none;
  validate(s);
  const Simulation sim(s, Particles{});
  const Checkpoint cp{sim.state(), DriverState{}, ""};
  TempDir dir;
  io::write_checkpoint(dir.file("empty.h5"), cp);
  const Checkpoint back = io::read_checkpoint(dir.file("empty.h5"));
  expect_same(cp.sim, back.sim);
  EXPECT_EQ(back.spec_toml, "");
}

TEST(CheckpointFile, AFailedWriteLeavesThePreviousCheckpoint) {
  TempDir dir;
  const std::string path = dir.file("cp.h5");
  Checkpoint cp{heap_on_floor().state(), DriverState{}, "first"};
  io::write_checkpoint(path, cp);
  cp.spec_toml = "second";
  io::write_checkpoint(path, cp);  // replaces the first
  EXPECT_EQ(io::read_checkpoint(path).spec_toml, "second");

  // PATH.tmp cannot be created (a directory is in the way): the write fails and PATH stays intact
  fs::create_directories(path + ".tmp/blocker");
  cp.spec_toml = "third";
  const std::string message = error_of([&] { io::write_checkpoint(path, cp); });
  EXPECT_TRUE(contains(message, path + ": cannot create the file " + path + ".tmp")) << message;
  EXPECT_EQ(io::read_checkpoint(path).spec_toml, "second");
}

TEST(CheckpointFile, ErrorsNameTheFile) {
  TempDir dir;
  const std::string missing = dir.file("missing.h5");
  EXPECT_EQ(error_of([&] { io::read_checkpoint(missing); }), missing + ": no such file");
  const std::string text = dir.file("text.h5");
  write_file(text, "not hdf5\n");
  EXPECT_EQ(error_of([&] { io::read_checkpoint(text); }), text + ": not an HDF5 file");
  const std::string state = dir.file("state.h5");
  io::write_state(state, awkward_grains());
  EXPECT_EQ(error_of([&] { io::read_checkpoint(state); }),
            state + ": not a siloflow checkpoint (no attribute siloflow_checkpoint_version of /)");
}

// A checkpoint this user may not read says so (it said "not an HDF5 file"). As root, whom
// permissions do not stop, the read is made as user nobody in a child.
TEST(CheckpointFile, OneThisUserMayNotReadIsRefusedSayingSo) {
  TempDir dir;
  fs::permissions(dir.file(""), fs::perms::owner_all | fs::perms::group_exec | fs::perms::others_exec);
  const std::string path = dir.file("private.h5");
  write_file(path, "not hdf5 either\n");
  fs::permissions(path, fs::perms::owner_read | fs::perms::owner_write);
  const std::string expected = path + ": cannot read it (Permission denied)";
  if (::geteuid() != 0) {
    fs::permissions(path, fs::perms::none);
    EXPECT_EQ(error_of([&] { io::read_checkpoint(path); }), expected);
    return;
  }
  int out[2];
  ASSERT_EQ(::pipe(out), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(out[0]);
    if (::setgid(65534) != 0 || ::setuid(65534) != 0) ::_exit(2);
    const std::string e = error_of([&] { io::read_checkpoint(path); });
    const ssize_t n = ::write(out[1], e.data(), e.size());
    ::_exit(n == static_cast<ssize_t>(e.size()) ? 0 : 3);
  }
  ::close(out[1]);
  std::string got;
  char buf[512];
  for (ssize_t n; (n = ::read(out[0], buf, sizeof buf)) > 0;) got.append(buf, static_cast<std::size_t>(n));
  ::close(out[0]);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "the child could not become nobody";
  EXPECT_EQ(got, expected);
}

// Damages a checkpoint in place: `edit` gets the file opened for writing.
void damage(const std::string& path, const std::function<void(hid_t)>& edit) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  edit(file);
  H5Fclose(file);
}

TEST(CheckpointFile, DamagedFileIsRefusedNamingTheDataset) {
  TempDir dir;
  const std::string path = dir.file("cp.h5");
  const Checkpoint cp{heap_on_floor().state(), DriverState{}, ""};

  io::write_checkpoint(path, cp);
  damage(path, [](hid_t file) { EXPECT_GE(H5Ldelete(file, "/grains/vz", H5P_DEFAULT), 0); });
  EXPECT_EQ(error_of([&] { io::read_checkpoint(path); }), path + ": missing dataset /grains/vz");

  io::write_checkpoint(path, cp);
  damage(path, [](hid_t file) {
    const hid_t set = H5Dopen2(file, "/neighbor_list/partner", H5P_DEFAULT);
    const hsize_t first = 0, one = 1;
    const hid_t space = H5Dget_space(set);
    H5Sselect_hyperslab(space, H5S_SELECT_SET, &first, nullptr, &one, nullptr);
    const hid_t value_space = H5Screate_simple(1, &one, nullptr);
    const std::uint32_t outside = 1000;
    EXPECT_GE(H5Dwrite(set, H5T_NATIVE_UINT32, value_space, space, H5P_DEFAULT, &outside), 0);
    H5Sclose(value_space);
    H5Sclose(space);
    H5Dclose(set);
  });
  EXPECT_EQ(error_of([&] { io::read_checkpoint(path); }), path + ": neighbor_list/partner: index 1000 is not a grain");

  io::write_checkpoint(path, cp);
  damage(path, [](hid_t file) {
    const hid_t group = H5Gopen2(file, "/driver", H5P_DEFAULT);
    EXPECT_GE(H5Adelete(group, "phase"), 0);
    H5Gclose(group);
  });
  EXPECT_EQ(error_of([&] { io::read_checkpoint(path); }), path + ": missing attribute phase of /driver");
}

// ---------------------------------------------------------------------------
// Restart: Simulation level

enum class Outlet { closed, reinsert, drain };

struct RestartCase {
  int threads;
  Outlet outlet;
};

void set_outlet(Simulation& sim, Outlet outlet) {
  sim.set_aperture_open(outlet != Outlet::closed);
  sim.set_reinsertion(outlet == Outlet::reinsert);
}

void PrintTo(const RestartCase& c, std::ostream* out) {
  *out << "threads " << c.threads << ", outlet " << static_cast<int>(c.outlet);
}

std::string restart_case_name(const ::testing::TestParamInfo<RestartCase>& info) {
  const char* outlet[] = {"Closed", "Reinsert", "Drain"};
  return outlet[static_cast<int>(info.param.outlet)] + std::string("Threads") + std::to_string(info.param.threads);
}

class RestartFromCheckpoint : public ::testing::TestWithParam<RestartCase> {};

// A runs 3000 steps; B runs 1500, is checkpointed to a file, and C, built from
// the file alone, runs the other 1500: A and C agree in every bit.
TEST_P(RestartFromCheckpoint, ContinuesBitForBit) {
  constexpr std::int64_t kSteps = 3000, kStop = 1500;
  const auto [threads, outlet] = GetParam();
  const SimSpec spec = small_silo(threads);
  const Particles fill = silo_fill(spec);

  Simulation a(spec, fill);
  set_outlet(a, outlet);
  a.run_steps(kSteps);

  TempDir dir;
  const std::string path = dir.file("cp.h5");
  Simulation::State at_stop;
  {
    Simulation b(spec, fill);
    set_outlet(b, outlet);
    b.run_steps(kStop);
    at_stop = b.state();
    io::write_checkpoint(path, Checkpoint{at_stop, DriverState{}, to_toml(spec)});
  }
  Checkpoint cp = io::read_checkpoint(path);
  Simulation c(spec, cp.sim.grains);
  c.restore(std::move(cp.sim));
  c.run_steps(kSteps - kStop);

  expect_same(a.state(), c.state());
  // what the checkpoint had to carry was there, and mattered after it
  EXPECT_GT(nonzero(at_stop.list.xi), 100u);
  EXPECT_GT(nonzero(at_stop.wall_xi), 10u);
  EXPECT_GT(c.neighbor_list().builds(), at_stop.list.builds);
  if (outlet == Outlet::reinsert) { EXPECT_GT(c.counters().reinserted, at_stop.counters.reinserted); }
  if (outlet == Outlet::drain) { EXPECT_LT(c.particles().size(), at_stop.grains.size()); }
}

INSTANTIATE_TEST_SUITE_P(Cases, RestartFromCheckpoint,
                         ::testing::Values(RestartCase{1, Outlet::closed}, RestartCase{2, Outlet::closed},
                                           RestartCase{1, Outlet::reinsert}, RestartCase{2, Outlet::reinsert},
                                           RestartCase{1, Outlet::drain}, RestartCase{2, Outlet::drain}),
                         restart_case_name);

// The comparison above can fail: a restart that drops the tangential history
// (pairs and walls) drifts away from the uninterrupted run.
TEST(RestartWithoutHistory, DriftsFromTheUninterruptedRun) {
  const SimSpec spec = small_silo(1);
  const Particles fill = silo_fill(spec);
  Simulation a(spec, fill);
  a.run_steps(2000);
  Simulation b(spec, fill);
  b.run_steps(1000);
  Simulation::State s = b.state();
  for (Vec3& xi : s.list.xi) xi = Vec3{};
  for (Vec3& xi : s.wall_xi) xi = Vec3{};
  Simulation c(spec, s.grains);
  c.restore(std::move(s));
  c.run_steps(1000);
  std::size_t differing = 0;
  for (std::size_t i = 0; i < a.particles().size(); ++i) differing += a.particles().x[i] != c.particles().x[i];
  EXPECT_GT(differing, a.particles().size() / 2);
}

// ---------------------------------------------------------------------------
// Restart: through the driver (io.checkpoint_file, then io.restart_file)

struct Killed {};  // thrown from on_step: the run dies there

struct DriverRestartCase {
  const char* name;
  double kill_time;  // the run dies at the first step past this time [s] ...
  Phase phase;       // ... and leaves a checkpoint written in this phase
};

void PrintTo(const DriverRestartCase& c, std::ostream* out) { *out << c.name; }

class RestartThroughDriver : public ::testing::TestWithParam<DriverRestartCase> {};

// Fill, settle 0.02 s (the grains are still falling then), discharge 0.05 s
// with re-insertion; checkpoints every 250 steps. A runs through; B dies at
// kill_time; C restarts from B's last checkpoint and writes its own over it.
// A's and C's final checkpoints agree in every bit.
TEST_P(RestartThroughDriver, MatchesTheUninterruptedRun) {
  TempDir dir;
  spdlog::logger log("test");  // no sinks: quiet
  SimSpec spec = small_silo(1);
  spec.run.settle_time = 0.02;
  spec.run.discharge_time = 0.05;
  spec.io.checkpoint_every = 250;

  SimSpec a_spec = spec;
  a_spec.io.checkpoint_file = dir.file("a.h5");
  const RunSummary a = run(a_spec, log);

  SimSpec b_spec = spec;
  b_spec.io.checkpoint_file = dir.file("b.h5");
  std::int64_t killed_at = 0;
  const auto kill = [&](const Simulation& sim, const DriverState&) {
    if (sim.time() < GetParam().kill_time) return;
    killed_at = sim.steps();
    throw Killed{};
  };
  EXPECT_THROW(run(b_spec, log, kill), Killed);
  const Checkpoint left = io::read_checkpoint(b_spec.io.checkpoint_file);
  ASSERT_GT(killed_at % spec.io.checkpoint_every, 0) << "the run should die between two checkpoints";
  EXPECT_EQ(left.sim.step, killed_at - killed_at % spec.io.checkpoint_every);
  EXPECT_EQ(left.driver.phase, GetParam().phase);

  SimSpec c_spec = b_spec;
  c_spec.io.restart_file = b_spec.io.checkpoint_file;
  const RunSummary c = run(c_spec, log);

  EXPECT_EQ(a.steps, c.steps);
  EXPECT_EQ(bits(a.time), bits(c.time));
  EXPECT_EQ(a.crossed, c.crossed);
  EXPECT_EQ(bits(a.flow_rate_mass), bits(c.flow_rate_mass));
  EXPECT_GT(a.crossed, 0) << "grains should have left through the aperture";
  const Checkpoint a_end = io::read_checkpoint(a_spec.io.checkpoint_file);
  const Checkpoint c_end = io::read_checkpoint(c_spec.io.checkpoint_file);
  expect_same(a_end.sim, c_end.sim);
  expect_same(a_end.driver, c_end.driver);
  EXPECT_EQ(c_end.driver.phase, Phase::done);
  EXPECT_GT(c_end.sim.counters.reinserted, left.sim.counters.reinserted) << "re-insertion should follow the restart";
}

INSTANTIATE_TEST_SUITE_P(Cases, RestartThroughDriver,
                         ::testing::Values(DriverRestartCase{"DiesWhileSettling", 0.016, Phase::settle},
                                           DriverRestartCase{"DiesWhileDischarging", 0.056, Phase::discharge}),
                         [](const auto& info) { return std::string(info.param.name); });

// A run's end state (io.state_file) is the next run's start (io.init_file): a
// next run of zero steps writes back the same grains.
TEST(RestartChain, StateFileOfOneRunStartsTheNext) {
  TempDir dir;
  spdlog::logger log("test");
  SimSpec first = small_silo(1);
  first.run.settle_time = 0.005;
  first.run.discharge_time = 0.0;
  first.io.state_file = dir.file("first.h5");
  first.io.checkpoint_file = dir.file("first_cp.h5");
  run(first, log);
  const Particles end = io::read_checkpoint(first.io.checkpoint_file).sim.grains;
  const Particles written = io::read_state(first.io.state_file, first.material.particle.density);

  SimSpec second = small_silo(1);
  second.run.discharge_time = 0.0;
  second.io.init_file = first.io.state_file;
  second.io.state_file = dir.file("second.csv");
  const RunSummary summary = run(second, log);
  EXPECT_EQ(summary.steps, 0);
  EXPECT_EQ(summary.grains, static_cast<std::int64_t>(end.size()));
  const Particles read_back = io::read_state(second.io.state_file, second.material.particle.density);

  for (const Particles* p : {&written, &read_back}) {
    expect_same(p->id, end.id, "id");
    for (const auto member :
         {&Particles::x, &Particles::y, &Particles::z, &Particles::vx, &Particles::vy, &Particles::vz, &Particles::wx,
          &Particles::wy, &Particles::wz, &Particles::radius, &Particles::mass, &Particles::inertia})
      expect_same(p->*member, end.*member, "a grain array");
  }
}

// A state taken mid-discharge (io.init_file) continues as that discharge: a grain in
// the aperture's plane, falling, keeps falling freely, v_z(t) = v0 - g t and
// z(t) = v0 t - g t^2 / 2 (velocity Verlet is exact for constant gravity). The sim used to
// evaluate its first forces with the aperture still closed: the plate it overlapped by d/2
// threw the grain up at ~1e4 m/s (found loading LIGGGHTS's steady state for the bench).
TEST(InitState, AGrainInTheApertureKeepsFallingFreely) {
  TempDir dir;
  spdlog::logger log("test");
  SimSpec spec = small_silo(1);
  const double d = spec.particles.diameter, v0 = -0.3;
  {
    std::ofstream f(dir.file("falling.csv"));
    f << "x,y,z,vx,vy,vz,wx,wy,wz,d\n0,0,0,0,0," << v0 << ",0,0,0," << d << "\n";
  }
  spec.io.init_file = dir.file("falling.csv");
  spec.io.state_file = dir.file("end.csv");
  const double dt = time_step(spec);
  spec.run.discharge_time = 40 * dt;  // 40 steps: ~0.35 d of fall, still in the plate's reach
  validate(spec);
  const RunSummary summary = run(spec, log);
  ASSERT_GT(summary.steps, 0);
  const Particles end = io::read_state(spec.io.state_file, spec.material.particle.density);
  ASSERT_EQ(end.size(), 1u);
  const double t = summary.steps * dt, g = spec.run.gravity;
  EXPECT_NEAR(end.vz[0], v0 - g * t, 1e-9);
  EXPECT_NEAR(end.z[0], v0 * t - 0.5 * g * t * t, 1e-12);
  EXPECT_EQ(end.vx[0], 0.0);
}

// Output paths are checked before any work: a missing or unwritable directory, or a
// directory given as a file, fails at once naming the key, and nothing is computed (a
// run used to find the missing directory at its end, after the whole discharge).
TEST(OutputPaths, AreCheckedBeforeAnyStepNamingTheKey) {
  TempDir dir;
  spdlog::logger log("test");
  struct Case {
    const char* key;
    std::function<void(SimSpec&)> set;
    const char* says;
  };
  const std::string missing = dir.file("no/such/dir/out.h5");
  const std::vector<Case> cases{
      {"io.state_file", [&](SimSpec& s) { s.io.state_file = missing; }, "does not exist"},
      {"io.checkpoint_file", [&](SimSpec& s) { s.io.checkpoint_file = missing; }, "does not exist"},
      {"io.state_file", [&](SimSpec& s) { s.io.state_file = dir.file(""); }, "is a directory"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.key);
    SimSpec s = small_silo(1);
    s.run.settle_time = 1.0;  // would take a while if it ran
    c.set(s);
    const auto t0 = std::chrono::steady_clock::now();
    try {
      run(s, log);
      ADD_FAILURE() << "ran with a bad output path";
    } catch (const std::invalid_argument& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.rfind(std::string(c.key) + " = ", 0), 0u) << m;
      EXPECT_NE(m.find(c.says), std::string::npos) << m;
    }
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0)
        << "the check came after the work";
  }
  if (::geteuid() != 0) {  // root may write anywhere
    fs::create_directories(dir.file("ro"));
    fs::permissions(dir.file("ro"), fs::perms::owner_read | fs::perms::owner_exec);
    SimSpec s = small_silo(1);
    s.io.state_file = dir.file("ro/out.h5");
    EXPECT_THROW(run(s, log), std::invalid_argument);
    fs::permissions(dir.file("ro"), fs::perms::owner_all);
  }
}

}  // namespace
}  // namespace siloflow::sim
