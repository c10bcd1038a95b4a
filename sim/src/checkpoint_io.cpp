// Checkpoints: the full Simulation::State and DriverState in HDF5 (docs/checkpoint.md).
#include <hdf5.h>

#include <array>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "siloflow/common/atomic_file.hpp"
#include "siloflow/sim/checkpoint.hpp"
#include "siloflow/sim/walls.hpp"
#include "state_h5.hpp"

namespace siloflow::sim::io {
namespace {

using namespace detail;
using namespace common::hdf5;

constexpr std::int64_t kCheckpointVersion = 1;  // root attribute siloflow_checkpoint_version

// Every per-grain array of Particles but id, as (dataset name, member).
struct GrainArray {
  const char* name;
  Array<double> Particles::*member;
};
constexpr std::array<GrainArray, 18> kGrainArrays = {{
    {"x", &Particles::x},
    {"y", &Particles::y},
    {"z", &Particles::z},
    {"vx", &Particles::vx},
    {"vy", &Particles::vy},
    {"vz", &Particles::vz},
    {"wx", &Particles::wx},
    {"wy", &Particles::wy},
    {"wz", &Particles::wz},
    {"fx", &Particles::fx},
    {"fy", &Particles::fy},
    {"fz", &Particles::fz},
    {"tx", &Particles::tx},
    {"ty", &Particles::ty},
    {"tz", &Particles::tz},
    {"radius", &Particles::radius},
    {"mass", &Particles::mass},
    {"inertia", &Particles::inertia},
}};

void write_checkpoint_to(hid_t file, const Checkpoint& cp) {
  const Simulation::State& s = cp.sim;
  const hsize_t n = s.grains.size();
  write_attribute(file, "siloflow_checkpoint_version", kCheckpointVersion);
  write_text(file, "spec_toml", cp.spec_toml);
  {
    const Hid g = create_group(file, "grains");
    write_array(g.get(), "id", s.grains.id);
    for (const auto& [name, member] : kGrainArrays) write_array(g.get(), name, s.grains.*member);
  }
  {
    const Hid g = create_group(file, "walls");
    write_vec3s(g.get(), "xi", {n, Walls::kSlots}, s.wall_xi);
    write_flag(g.get(), "aperture_open", s.aperture_open);
  }
  {
    const Hid g = create_group(file, "neighbor_list");
    write_array(g.get(), "offsets", s.list.offsets);
    write_array(g.get(), "partner", s.list.partner);
    write_vec3s(g.get(), "xi", {s.list.xi.size()}, s.list.xi);
    write_array(g.get(), "x0", s.list.x0);
    write_array(g.get(), "y0", s.list.y0);
    write_array(g.get(), "z0", s.list.z0);
    write_attribute(g.get(), "builds", s.list.builds);
  }
  {
    const Hid g = create_group(file, "simulation");
    write_attribute(g.get(), "time", s.time);
    write_attribute(g.get(), "step", s.step);
    write_flag(g.get(), "reinsert", s.reinsert);
    write_attribute(g.get(), "insert_z", s.insert_z);
    write_text(g.get(), "rng", s.rng);
  }
  {
    const Hid g = create_group(file, "counters");
    write_attribute(g.get(), "crossed", s.counters.crossed);
    write_attribute(g.get(), "crossed_mass", s.counters.crossed_mass);
    write_attribute(g.get(), "left", s.counters.left);
    write_attribute(g.get(), "reinserted", s.counters.reinserted);
    write_attribute(g.get(), "reinsert_failed", s.counters.reinsert_failed);
  }
  {
    const Hid g = create_group(file, "driver");
    write_attribute(g.get(), "phase", static_cast<std::int32_t>(cp.driver.phase));
    write_attribute(g.get(), "phase_start", cp.driver.phase_start);
    write_attribute(g.get(), "open_time", cp.driver.open_time);
    write_attribute(g.get(), "open_crossed", cp.driver.open_crossed);
    write_attribute(g.get(), "open_crossed_mass", cp.driver.open_crossed_mass);
    // the stream: the run keeps its id and its sequence numbers across restarts
    write_text(g.get(), "run_id", cp.driver.run_id);
    if (!cp.driver.run_token.empty()) write_text(g.get(), "run_token", cp.driver.run_token);
    write_attribute(g.get(), "stream_seq", static_cast<std::int64_t>(cp.driver.stream_seq));
    write_attribute(g.get(), "snapshots", cp.driver.snapshots);
    write_attribute(g.get(), "snap_crossed", cp.driver.snap_crossed);
    write_attribute(g.get(), "snap_crossed_mass", cp.driver.snap_crossed_mass);
  }
}

// The list must index only existing grains and entries (the pair loop trusts it).
void check_list(const NeighborList::State& list, std::size_t n) {
  if (list.offsets.size() != n + 1)
    throw std::runtime_error("neighbor_list/offsets has " + std::to_string(list.offsets.size()) + " values, expected " +
                             std::to_string(n + 1) + " (grains + 1)");
  if (list.offsets.front() != 0 || list.offsets.back() != list.partner.size() ||
      !std::is_sorted(list.offsets.begin(), list.offsets.end()))
    throw std::runtime_error("neighbor_list/offsets: must rise from 0 to the length of neighbor_list/partner");
  for (const std::uint32_t j : list.partner)
    if (j >= n) throw std::runtime_error("neighbor_list/partner: index " + std::to_string(j) + " is not a grain");
}

Checkpoint read_checkpoint_from(hid_t file) {
  if (H5Aexists(file, "siloflow_checkpoint_version") <= 0)
    throw std::runtime_error("not a siloflow checkpoint (no attribute siloflow_checkpoint_version of /)");
  const auto version = read_attribute<std::int64_t>(file, "siloflow_checkpoint_version");
  if (version != kCheckpointVersion)
    throw std::runtime_error("checkpoint version " + std::to_string(version) + "; this siloflow reads version " +
                             std::to_string(kCheckpointVersion));
  Checkpoint cp;
  Simulation::State& s = cp.sim;
  cp.spec_toml = read_text(file, "spec_toml");
  {
    const Hid g = open_group(file, "grains");
    read_array_into(s.grains.id, g.get(), "id");
    for (const auto& [name, member] : kGrainArrays) read_array_into(s.grains.*member, g.get(), name, s.grains.size());
  }
  const hsize_t n = s.grains.size();
  {
    const Hid g = open_group(file, "walls");
    s.wall_xi = read_vec3s(g.get(), "xi", {n, Walls::kSlots});
    s.aperture_open = read_flag(g.get(), "aperture_open");
  }
  {
    const Hid g = open_group(file, "neighbor_list");
    s.list.offsets = read_array<std::uint32_t>(g.get(), "offsets");
    read_array_into(s.list.partner, g.get(), "partner");
    s.list.xi = read_vec3s<HugePageAllocator<Vec3>>(g.get(), "xi", {s.list.partner.size()});
    read_array_into(s.list.x0, g.get(), "x0", n);
    read_array_into(s.list.y0, g.get(), "y0", n);
    read_array_into(s.list.z0, g.get(), "z0", n);
    s.list.builds = read_attribute<std::int64_t>(g.get(), "builds");
    check_list(s.list, n);
  }
  {
    const Hid g = open_group(file, "simulation");
    s.time = read_attribute<double>(g.get(), "time");
    s.step = read_attribute<std::int64_t>(g.get(), "step");
    s.reinsert = read_flag(g.get(), "reinsert");
    // checkpoints from before the fixed insertion height lack it: fixed again at the next re-insertion
    s.insert_z = H5Aexists(g.get(), "insert_z") > 0 ? read_attribute<double>(g.get(), "insert_z") : -1.0;
    s.rng = read_text(g.get(), "rng");
  }
  {
    const Hid g = open_group(file, "counters");
    s.counters.crossed = read_attribute<std::int64_t>(g.get(), "crossed");
    s.counters.crossed_mass = read_attribute<double>(g.get(), "crossed_mass");
    s.counters.left = read_attribute<std::int64_t>(g.get(), "left");
    s.counters.reinserted = read_attribute<std::int64_t>(g.get(), "reinserted");
    s.counters.reinsert_failed = read_attribute<std::int64_t>(g.get(), "reinsert_failed");
  }
  {
    const Hid g = open_group(file, "driver");
    const auto phase = read_attribute<std::int32_t>(g.get(), "phase");
    if (phase < static_cast<int>(Phase::settle) || phase > static_cast<int>(Phase::done))
      throw std::runtime_error("driver/phase = " + std::to_string(phase) +
                               ": must be 0 (settle), 1 (discharge) or 2 (done)");
    cp.driver.phase = static_cast<Phase>(phase);
    cp.driver.phase_start = read_attribute<double>(g.get(), "phase_start");
    cp.driver.open_time = read_attribute<double>(g.get(), "open_time");
    cp.driver.open_crossed = read_attribute<std::int64_t>(g.get(), "open_crossed");
    cp.driver.open_crossed_mass = read_attribute<double>(g.get(), "open_crossed_mass");
    if (H5Aexists(g.get(), "stream_seq") > 0) {  // checkpoints from before streaming lack these
      cp.driver.run_id = read_text(g.get(), "run_id");
      if (H5Lexists(g.get(), "run_token", H5P_DEFAULT) > 0) cp.driver.run_token = read_text(g.get(), "run_token");
      cp.driver.stream_seq = static_cast<std::uint64_t>(read_attribute<std::int64_t>(g.get(), "stream_seq"));
      cp.driver.snapshots = read_attribute<std::int64_t>(g.get(), "snapshots");
      cp.driver.snap_crossed = read_attribute<std::int64_t>(g.get(), "snap_crossed");
      cp.driver.snap_crossed_mass = read_attribute<double>(g.get(), "snap_crossed_mass");
    }
  }
  return cp;
}

}  // namespace

void write_checkpoint(const std::string& path, const Checkpoint& checkpoint) {
  const QuietHdf5 quiet;
  common::replace_atomically(path, [&](const std::string& tmp) {
    naming(path, [&] {
      Hid file = create_file(tmp);
      // private before anything is written: it holds the run's token (driver/run_token)
      std::filesystem::permissions(tmp, std::filesystem::perms::owner_read | std::filesystem::perms::owner_write);
      write_checkpoint_to(file.get(), checkpoint);
      close_file(file, tmp);
    });
  });
}

Checkpoint read_checkpoint(const std::string& path) {
  const QuietHdf5 quiet;
  return naming(path, [&] {
    const Hid file = open_file(path);
    return read_checkpoint_from(file.get());
  });
}

}  // namespace siloflow::sim::io
