#pragma once
// The run driver: fill the silo (aperture closed), let it settle, open it and
// discharge with re-insertion until the configured time; write state, checkpoints
// and VTK files at their intervals and progress lines to the injected logger.
// A run restarted from a checkpoint continues exactly where the checkpoint was
// written (same phase, same step, bit-identical state for the same threads).
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "siloflow/sim/checkpoint.hpp"
#include "siloflow/sim/driver_state.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/spec.hpp"

namespace spdlog {
class logger;
}
namespace siloflow::proto {
class Sink;
struct RunInfo;
}  // namespace siloflow::proto

namespace siloflow::sim {

// What a run reports as it goes and at the end.
struct RunSummary {
  std::int64_t steps = 0;
  double time = 0.0;
  double discharge_time = 0.0;    // simulated time with the aperture open
  std::int64_t crossed = 0;       // net grains through z = 0 since opening
  double flow_rate_mass = 0.0;    // kg/s since opening
  double flow_rate_grains = 0.0;  // grains/s since opening
  std::int64_t grains = 0;
  double wall_seconds = 0.0;
  double particle_steps_per_second = 0.0;
  std::int64_t snapshots = 0;            // snapshots streamed
  std::string end_reason = "completed";  // completed, interrupted, stopped
};

// What a caller hands in besides the spec.
struct RunHooks {
  // called after every step (tests)
  std::function<void(const Simulation&, const DriverState&)> on_step;
  // where the run's messages go (run_start, a snapshot every snapshot_steps()
  // steps while discharging, heartbeats, run_end); nullptr = no streaming
  proto::Sink* sink = nullptr;
  // set (e.g. by SIGINT/SIGTERM) to end the run early: final outputs and a
  // checkpoint are written and run_end says "interrupted"
  const std::atomic<bool>* stop = nullptr;
  // polled every few steps; returns true when the run should stop (a control
  // message from the analyzer: the run converged); run_end says "stopped"
  std::function<bool()> stop_requested;
  // polled with stop_requested; returns true once the lossless stream has stopped and
  // the run must not go on without it (stream.required): run_end says "stream_lost"
  std::function<bool()> stream_lost;
};

// Builds the initial grains: from io.restart_file, io.init_file, or the fill.
// Runs to the end.
RunSummary run(const SimSpec& spec, spdlog::logger& log, const RunHooks& hooks = {});
inline RunSummary run(const SimSpec& spec, spdlog::logger& log,
                      std::function<void(const Simulation&, const DriverState&)> on_step) {
  RunHooks h;
  h.on_step = std::move(on_step);
  return run(spec, log, h);
}

// The run_start record of a run: its parameters as the collector needs them.
proto::RunInfo run_info(const SimSpec& spec, const std::string& run_id, std::int64_t particles);
// The same with the time step and the spec's TOML already worked out.
proto::RunInfo run_info(const SimSpec& spec, const std::string& run_id, std::int64_t particles, double dt,
                        const std::string& spec_toml);
// stream.run_id, or one made from dim, R, seed, the date and the process id.
std::string make_run_id(const SimSpec& spec);

// The fill alone: grains on a jittered lattice filling the silo column from the
// bottom, aperture closed, at rest but for small random velocities (fill.cpp).
Particles fill_silo(const SimSpec& spec, std::mt19937_64& rng);

}  // namespace siloflow::sim
