#pragma once
// The silo benchmark (SPEC section 4): a silo discharging steadily with the
// paper's material (E = 7.2e10 Pa, nu = 0.2, e = 0.8, mu = 0.5, rho = 2500) and
// time step (5e-7 s), timed over a fixed number of steps.
//
// Geometry, for N grains of d = 1 mm (N0 = 20000 in 3D, the reference silo; 10000 in 2D):
//   3D: H = 10 d s, R = 3 d;  2D: H = 50 d s, R = 5 d
//   above N0 the silo widens and keeps the reference packing's height (~58 d in 3D, ~95 d
//   in 2D), s = (N / N0)^(1/2) in 3D, N / N0 in 2D, so the preparation's stages last as long
//   at any N (a taller packing needs longer ones); below N0 it shrinks in every direction,
//   s = (N / N0)^(1/3) in 3D, (N / N0)^(1/2) in 2D.
// Preparation (cached, keyed by dim, N, seed and warm-up, so a rerun only times; or
// `state_file`, below), five stages, each logging its progress every few seconds:
//  1. the packing by sequential deposition (deposit.hpp): every grain at rest on its
//     supports, in seconds (27 s at 1e6 grains). Until `_p6` a fill on a lattice settled
//     dynamically at E/1e4 until every grain was slower than 0.02 m/s: 20,600 steps at
//     2e4 grains, to its cap at 1e6, about half of those preparations (1 h 02 min in 3D);
//  2. the deposited grains touch at zero overlap: at E/1000, aperture closed, every grain
//     damped (1200 / s, about twice the lowest compression mode of the bed) for 5 ms, the
//     bed relaxes to its compression under its weight without ringing (a deposited 2D
//     packing, stable grain by grain but not as a whole, also collapses slowly undamped);
//  3. open at E/1000 and let the discharge (with re-insertion) develop for 0.02 s;
//  4. raise E by quarter decades while it flows (0.75 ms each, longer in proportion for a
//     packing taller than the reference's ~58 d: the packing follows; decade jumps left it
//     dilated, 1.76 contacts per grain against LIGGGHTS's 2.6-3.0 on its slowly ramped
//     state, and a dilated packing runs faster), by Simulation::set_material;
//  5. discharge for `warmup_time` (0.002 s) at full stiffness and on, 1 ms (likewise
//     scaled) at a time, until the contacts per grain rise by less than 2 % (at most 0.05 s,
//     scaled): the static bed, sprung off its contacts by the stiffening, settles back.
// Only then are `steps` steps timed, from that dense, relaxed, steadily discharging state.
// Softer stages use their own safe step when it is larger than the benchmark's, so nearly
// all of the flow develops where a step is cheap. What is left is physical: a discharge
// takes ~0.02 s to develop (40,000 steps at full stiffness, hence the soft stages), and a
// static bed follows a rise of E only over a few periods of its lowest mode (a faster
// ramp, even damped, springs it off its contacts), so stages 3-5 cost about as many
// particle-steps as the 20,000 timed ones.
//
// The timed run starts with the grains in Morton order (Simulation::sort_grains,
// as LIGGGHTS sorts its atoms) and re-sorts every `sort_every` list builds. With
// `shuffle` the grains are first put in random order, the order a long run's
// re-insertions leave them in, to show what the sorting is worth (shuffle with
// sort_every = 0: never sorted).
#include <atomic>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace spdlog {
class logger;
}
namespace siloflow::proto {
class Sink;
}

namespace siloflow::sim {

struct BenchSpec {
  int dim = 3;
  std::int64_t particles = 20000;
  std::int64_t steps = 20000;
  int threads = 1;
  double dt = 5e-7;
  double warmup_time = 0.002;          // [s] of discharge at full stiffness before timing
  int sort_every = 10;                 // run.sort_every of the timed run (0: never sorted)
  bool shuffle = false;                // grains in random order before timing (see above)
  bool simd = true;                    // run.simd of the timed run (false: the scalar pair loop)
  std::int64_t prefetch_from = 50000;  // run.prefetch_from of the timed run (its default)
  std::uint64_t seed = 1;
  std::string cache_dir;            // empty: no cache
  std::int64_t snapshot_every = 0;  // with a sink: a snapshot every this many timed steps
  // A given state instead of the prepared one (io::read_state: CSV or HDF5, e.g. another
  // code's steady state converted by bench/liggghts/dump2state.py), so two codes time the
  // same grains: the silo is the one `particles` names, the grains are the file's; then
  // `state_warmup_steps` untimed steps at full stiffness build the contact histories.
  std::string state_file;
  std::int64_t state_warmup_steps = 200;
  // Set (SIGINT/SIGTERM): the preparation stops within 100 steps, caches nothing, and
  // run_bench throws BenchInterrupted.
  const std::atomic<bool>* stop = nullptr;
};

struct BenchInterrupted : std::runtime_error {
  BenchInterrupted() : std::runtime_error("bench: interrupted while preparing the state (nothing was cached)") {}
};

struct BenchResult {
  double seconds = 0.0;
  std::int64_t grains = 0;  // timed grains
  double particle_steps_per_second = 0.0;
  std::int64_t grains_in_silo = 0;   // centres above z = 0 at the end
  double flow_rate_grains = 0.0;     // grains/s through the aperture in the timed window
  std::int64_t list_builds = 0;      // neighbour-list rebuilds in the timed window
  double neighbors_per_grain = 0.0;  // half-list entries per grain at the end
  double contacts_per_grain = 0.0;
  double H_d = 0.0, R_d = 0.0;
  std::int64_t snapshots = 0;        // snapshots streamed in the timed window
  double contacts_per_second = 0.0;  // grain-grain contacts resolved per second (contacts at the end x steps / s)
  bool prefetch = false;             // the timed run's pair loop prefetched (Simulation::prefetches)
};

// The ceiling: the contact kernel alone, by default on work that sits in cache.
//  - law: HertzMindlin::force on 4,096 made-up contacts (overlaps, normals, relative
//    velocities and histories drawn so that about a third slip), each history reset
//    before every pass; contacts per second is the arithmetic's own speed.
//  - pair loop: detail::pair_loop (the step's own loop, gather of both grains and
//    scatter of both forces) over a face-centred cubic cluster of 1,372 grains
//    pressed 0.1 % together, so every list entry is a contact (12 per grain, 6 in the
//    half list), about 0.3 MB: in L2.
//  - the same two with the law in SIMD lanes (contact_batch.hpp): the kernel alone over
//    the cluster's contacts batched once (its gathers of both grains included), and
//    detail::batched_pair_loop over the cluster.
// One thread, the paper's material and time step, `seconds` of timing per part.
//
// The cluster may be made larger (KernelBenchSpec::cluster_grains, up to the silo's N)
// to put the same work out of cache: the grains go along the Morton curve as the step's
// do, and the two pair loops prefetch from prefetch_from grains on (the step's rule; 0:
// at every size). At one prefetch setting for every N, the ceiling's fall with N is what
// leaving the caches costs the batched loop alone, against which the step's own rise
// with N is measured. The SIMD law alone is timed only on clusters of the default size
// or less (its batches, ~170 B a contact, would otherwise stream from memory).
// Every list history is reset before each pass, outside the timed part (what the reset
// wrote is then in cache, which a step's pass does not have).
struct KernelBenchSpec {
  std::int64_t cluster_grains = 1372;  // FCC, 4 L^3 grains for the nearest L (L >= 2)
  std::int64_t prefetch_from = 50000;  // as run.prefetch_from
  double seconds = 3.0;                // of timing per part
};
struct KernelBenchResult {
  double law_contacts_per_second = 0.0;
  double pair_loop_contacts_per_second = 0.0;
  double simd_law_contacts_per_second = 0.0;  // 0: not timed (a cluster above the default)
  double simd_pair_loop_contacts_per_second = 0.0;
  std::int64_t pair_loop_contacts = 0;  // entries of the cluster's half list
  double slip_fraction = 0.0;           // of the law's made-up contacts, first pass
  std::int64_t cluster_grains = 0;      // grains in the cluster as built
  std::int64_t touching_entries = 0;    // list entries the distance tests find touching (all of them)
  bool prefetch = false;                // the pair loops prefetched
};
KernelBenchResult run_kernel_bench(const KernelBenchSpec& k);

// With `sink` and snapshot_every > 0 the timed steps also stream snapshots there
// (the cost of streaming is part of the timing).
BenchResult run_bench(const BenchSpec& b, spdlog::logger& log, proto::Sink* sink = nullptr);

}  // namespace siloflow::sim
