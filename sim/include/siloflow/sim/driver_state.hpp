#pragma once
// Where the run driver (driver.hpp) is in a run: its phase, when the aperture opened,
// the flow counters at the opening and at the last snapshot, and the stream's position.
// Kept in checkpoints, so a restarted run continues its phase and its stream.
#include <cstdint>
#include <string>

namespace siloflow::sim {

enum class Phase : int { settle = 0, discharge = 1, done = 2 };

struct DriverState {
  Phase phase = Phase::settle;
  double phase_start = 0.0;       // simulated time the phase began [s]
  double open_time = 0.0;         // time the aperture opened [s]
  std::int64_t open_crossed = 0;  // counters at opening (flow rate since)
  double open_crossed_mass = 0.0;
  // the stream (kept in checkpoints so a restarted run continues its sequence)
  std::string run_id;
  std::string run_token;          // the run's secret in the collector (proto::RunInfo::token)
  std::uint64_t stream_seq = 0;   // next sequence number
  std::int64_t snapshots = 0;     // snapshots sent
  std::int64_t snap_crossed = 0;  // counters at the last snapshot (crossings since it)
  double snap_crossed_mass = 0.0;
};

}  // namespace siloflow::sim
