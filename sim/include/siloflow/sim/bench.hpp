#pragma once
// The silo benchmark (SPEC section 4): a silo discharging steadily with the
// paper's material (E = 7.2e10 Pa, nu = 0.2, e = 0.8, mu = 0.5, rho = 2500) and
// time step (5e-7 s), timed over a fixed number of steps.
//
// Geometry, for N grains of d = 1 mm:
//   3D: H = 10 d s, R = 3 d, s = (N / 20000)^(1/3)   (N = 20000: the reference silo)
//   2D: H = 50 d s, R = 5 d, s = (N / 10000)^(1/2)
// Preparation (cached, keyed by dim, N, seed and warm-up, so a rerun only times):
// fill on a lattice and settle with a soft modulus (E / 1000), open the
// aperture and let the discharge (with re-insertion) develop for 0.05 s, raise
// E by decades while it flows (0.003 s at E/100 and E/10: a packing stiffened
// in one jump dilates and then runs unrealistically fast), then discharge for
// `warmup_time` at full stiffness. Only then are `steps` steps timed, from that
// dense, relaxed, steadily discharging state. Softer stages use their own safe
// step when it is larger than the benchmark's.
#include <cstdint>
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
  double warmup_time = 0.03;  // [s] of discharge before timing
  std::uint64_t seed = 1;
  std::string cache_dir;            // empty: no cache
  std::int64_t snapshot_every = 0;  // with a sink: a snapshot every this many timed steps
};

struct BenchResult {
  double seconds = 0.0;
  double particle_steps_per_second = 0.0;
  std::int64_t grains_in_silo = 0;   // centres above z = 0 at the end
  double flow_rate_grains = 0.0;     // grains/s through the aperture in the timed window
  std::int64_t list_builds = 0;      // neighbour-list rebuilds in the timed window
  double neighbors_per_grain = 0.0;  // half-list entries per grain at the end
  double contacts_per_grain = 0.0;
  double H_d = 0.0, R_d = 0.0;
  std::int64_t snapshots = 0;  // snapshots streamed in the timed window
};

// With `sink` and snapshot_every > 0 the timed steps also stream snapshots there
// (the cost of streaming is part of the timing).
BenchResult run_bench(const BenchSpec& b, spdlog::logger& log, proto::Sink* sink = nullptr);

}  // namespace siloflow::sim
