#pragma once
// Automatic detection of the end of the start-up transient (BinningSpec::
// transient_time < 0). Internal to the collector.
//
// Each snapshot's header gives the net grains that crossed z = 0 since the
// previous snapshot (one snapshot interval). With w = transient_window, after
// each snapshot with at least 2w intervals seen, let N2 be the crossings in the
// last w intervals (the newest w snapshots) and N1 those in the w intervals
// before them. The transient ends at the first snapshot where
//     N1 + N2 > 0   and   |N1 - N2| <= 2 sqrt(N1 + N2),
// i.e. the two windows' counts agree within two standard deviations of a
// Poisson difference: the flow rate no longer drifts measurably. That snapshot
// is not averaged; it gives the reference time for the first averaged interval,
// and averaging starts with the next snapshot. Every received snapshot counts as
// one interval (a lost snapshot's crossings are missing from its window).
#include <cstdint>
#include <vector>

namespace siloflow::collector {

class TransientDetector {
 public:
  explicit TransientDetector(int window = 5);
  // The crossed count of one more snapshot; true exactly once, at the snapshot
  // where the transient ends (false before and after).
  bool add(std::int64_t crossed);
  bool done() const { return done_; }
  int window() const { return w_; }

 private:
  int w_;
  std::vector<std::int64_t> ring_;  // the last 2w counts
  std::int64_t seen_ = 0;
  bool done_ = false;
};

}  // namespace siloflow::collector
