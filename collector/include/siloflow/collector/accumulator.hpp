#pragma once
// RunAccumulator: the online averages of one run (SPEC section 1).
//
// For every snapshot after the transient, each bin's grains give one snapshot
// mean of v_z (box kernel: the grains with centre in r-h_r <= r' < r+h_r and
// z-h_z <= z' < z+h_z; the bins overlap), its number density and mass-flux
// density; the run's means are the means over snapshots of these (Welford
// updates, no sum of squares). Standard errors come from batch means: the
// snapshots are grouped in consecutive batches, and when 2K complete batches
// exist adjacent pairs are merged, so between K and 2K batches are kept and the
// batch length grows with the run (consistent batch means); the error of a mean
// is the standard deviation of its batch means over sqrt(number of batches).
// Grains outside the binned region are counted apart, never folded into the
// last bin. The flow rate W is the crossed mass over the averaged time, with
// its error from batch means of the per-snapshot rates.
//
// The transient after the aperture opened is left out: either a configured
// time, or automatically (see transient detection in the implementation's
// header comment and docs).
#include <memory>

#include "siloflow/collector/binning_spec.hpp"
#include "siloflow/collector/fields.hpp"
#include "siloflow/proto/messages.hpp"

namespace siloflow::collector {

class RunAccumulator {
 public:
  RunAccumulator(const BinningSpec& spec, const proto::RunInfo& run);
  ~RunAccumulator();
  RunAccumulator(RunAccumulator&&) noexcept;
  RunAccumulator& operator=(RunAccumulator&&) noexcept;

  // One snapshot (header + SoA arrays, as received).
  void add(std::uint64_t seq, const proto::SnapshotHeader& h, const proto::SnapshotArrays& a);
  Fields fields() const;
  std::int64_t snapshots() const;  // received so far

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace siloflow::collector
