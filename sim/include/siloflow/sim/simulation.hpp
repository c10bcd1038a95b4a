#pragma once
// Simulation: the running DEM system built from a validated SimSpec. It owns the
// grains, the walls, the contact laws, the neighbour list and the counters, and
// advances them by whole time steps. Phases (fill, settle, discharge), output and
// progress are the driver's business (driver.hpp), not this object's.
//
// Integration: velocity Verlet (second order) for translation and rotation,
//   v += dt/2 (F/m - g e_z), w += dt/2 T/I;  x += dt v;  forces(x, v, w);
//   v += dt/2 (F/m - g e_z), w += dt/2 T/I.
// Quasi-2D (geometry.dim = 2): y = vy = 0 and w = (0, wy, 0) exactly; the
// y-force and the x, z torques are discarded.
// Flow counting: every crossing of z = 0 downwards adds one (and the grain's
// mass), upwards subtracts one. A grain below z = -exit_depth has left; with
// re-insertion on it is put back, without overlap, at a random place 0.5 to
// 1.5 d above the insertion height (higher, by a diameter per 50 tries, where
// that band is full), its id kept, its contact history cleared, without spin,
// moving down with the packing's top layer: v = (0, 0, mean v_z of the grains
// 2-6 d below the insertion height), zero while the top is still at rest. (Put
// back at rest, a grain needs ~14 ms to fall its first diameter: where the top
// sinks fast, at R = 25 d in the 2D lab silo 0.2 m/s, 45,000 grains/s, the band
// filled, ~330 grains waited below the silo and the sim slowed 20-fold. Started
// with the layer's speed, the rain is as dense as the packing it lands on
// allows, and it lands at the packing's own speed.) The
// insertion height is fixed: the top of the packing (the highest grain touching
// a grain or a wall) when the first grain leaves, i.e. of the packing as it was
// at the opening, kept in checkpoints. (A height taken afresh at every
// re-insertion rose without bound once the rain of re-inserted grains was dense
// enough for its grains to touch one another: at R = 25 d in the 2D lab silo,
// 45,000 grains/s, the top climbed from 130 d to 390 d in one second and the
// packing below thinned, raising W by 18 %.)
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "siloflow/sim/contact/laws.hpp"
#include "siloflow/sim/forces.hpp"
#include "siloflow/sim/neighbor_list.hpp"
#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/spec.hpp"
#include "siloflow/sim/walls.hpp"

namespace siloflow::sim {

struct FlowCounters {
  std::int64_t crossed = 0;   // net grains crossing z = 0 downwards
  double crossed_mass = 0.0;  // their net mass [kg]
  std::int64_t left = 0;      // grains that left below the exit depth
  std::int64_t reinserted = 0;
  std::int64_t reinsert_failed = 0;  // re-insertions that found no free place (retried later)
};

class Simulation {
 public:
  // `aperture_open`: the plate's state for the first force evaluation, here. A state
  // taken mid-discharge has grains in the aperture's plane; built closed and opened after,
  // they would take the closed plate's push (overlaps up to d/2) as their first kick.
  Simulation(const SimSpec& spec, Particles grains, bool aperture_open = false);

  void step();
  void run_steps(std::int64_t n) {
    for (std::int64_t s = 0; s < n; ++s) step();
  }

  const SimSpec& spec() const { return spec_; }
  Particles& particles() { return p_; }
  const Particles& particles() const { return p_; }
  const Walls& walls() const { return walls_; }
  // From the next force evaluation on (the forces of this step stay the closed or open
  // plate's); to start from a discharging state, construct it open.
  void set_aperture_open(bool open) { walls_.aperture_open = open; }
  // The same run under other contact parameters (s: this run's spec with another
  // `material` and `run.dt`, e.g. a stiffer modulus and its step): the laws and the step
  // change, everything else carries on (grains, forces, contacts and their histories,
  // time). The benchmark's preparation raises E this way in small steps.
  void set_material(const SimSpec& s);
  void set_reinsertion(bool on) { reinsert_ = on; }

  double dt() const { return dt_; }
  double time() const { return time_; }
  std::int64_t steps() const { return step_; }
  const FlowCounters& counters() const { return counters_; }
  // The height re-inserted grains are placed above [m] (< 0 until the first re-insertion).
  double insertion_height() const { return insert_z_; }
  // The vertical velocity the grains put back at the last re-insertion started with [m/s].
  double reinsertion_velocity() const { return reinsert_vz_; }
  const NeighborList& neighbor_list() const { return list_; }
  int threads() const { return threads_; }
  // Whether the pair loop prefetches (prefetch.hpp): from run.prefetch_from grains on.
  bool prefetches() const { return static_cast<std::int64_t>(p_.size()) >= spec_.run.prefetch_from; }

  // Energies [J]: translational + rotational kinetic, gravitational (m g z), and
  // the elastic energy of the normal springs (grain pairs and walls).
  double kinetic_energy() const;
  double potential_energy() const;
  double elastic_energy() const;
  double max_speed() const;
  std::int64_t grains_above_aperture() const;  // centres with z > 0

  // The grains along a Morton curve (morton.hpp), every per-grain array and the list
  // with them; step() does it every run.sort_every builds, right after the build.
  void sort_grains();
  // Any re-ordering: the grain at old_of_new[k] goes to place k (a permutation), its
  // per-grain state and its pairs' histories with it. Nothing physical changes.
  void reorder(const std::vector<std::uint32_t>& old_of_new);

  // Full state for checkpoints; restore() continues bit for bit.
  struct State {
    Particles grains;
    std::vector<Vec3> wall_xi;
    NeighborList::State list;
    std::string rng;
    double time = 0.0;
    std::int64_t step = 0;
    FlowCounters counters;
    bool aperture_open = false;
    bool reinsert = false;
    double insert_z = -1.0;  // insertion height [m]; < 0 = not fixed yet
  };
  State state() const;
  void restore(State s);

 private:
  // Pair and wall forces; zeroed: the force arrays already hold zeros; kick: each
  // grain's closing half kick follows as soon as its force is complete.
  void compute_forces(bool zeroed, bool kick);
  // After a list build (or a restore): which grains may touch a wall before the next
  // build (Walls::near, margin = skin); the others' wall-history slots are cleared.
  void refresh_near_wall();

  // v += h (F/m - g e_z), w += h T/I (h = dt/2): the kick of both halves of the step
  void half_kick(std::size_t i, double h, double g, bool q2);
  void exit_and_reinsert();
  void refresh_inverses();
  double top_of_packing() const;  // highest grain in contact [m]

  SimSpec spec_;
  Particles p_;
  Walls walls_;
  contact::Law pair_law_, wall_law_;  // the same law (contact.law), each with its pair's parameters
  NeighborList list_;
  ForceBuffers buffers_;
  std::vector<Vec3> wall_xi_;
  Array<double> inv_mass_, inv_inertia_;  // 1/m, 1/I, derived from p_
  GrainSizes sizes_;                      // derived from p_ with them
  std::vector<std::uint8_t> fresh_;
  std::vector<std::uint8_t> near_wall_;  // per grain: may touch a wall before the next build
  bool any_fresh_ = false;
  std::mt19937_64 rng_;
  double dt_;
  double g_;
  double time_ = 0.0;
  std::int64_t step_ = 0;
  int threads_;
  bool quasi2d_;
  bool reinsert_;
  double z_exit_;
  double insert_z_ = -1.0;    // fixed at the first re-insertion (< 0: not yet)
  double reinsert_vz_ = 0.0;  // last re-insertion's start velocity (recomputed at each)
  FlowCounters counters_;
  std::vector<StepOpened> opened_;  // per thread: what its grains' opening of a step found
};

// The law (contact.law) for the pair (grain-grain) and wall contacts of a spec.
contact::Law pair_law(const SimSpec& spec);
contact::Law wall_law(const SimSpec& spec);

}  // namespace siloflow::sim
