#pragma once
// RunAccumulator: the online averages of one run (SPEC section 1).
//
// For every snapshot after the transient, each bin's grains give one snapshot
// mean of v_z (box kernel: the grains with centre in r-h_r <= r' < r+h_r and
// z-h_z <= z' < z+h_z; the bins overlap), its number density and mass-flux
// density; the run's means are the means over snapshots of these (from plain
// sums kept per batch: sum of the snapshot means of v_z over the snapshots with
// data; sums of counts and flux for the others; no sum of squares). Standard errors come from batch means: the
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
//
// Details (the formulas are in the headers named):
// - grid and box bins: grid_rz.hpp; smooth kernels (lucy, gaussian) and their
//   normalisation V_eff: kernel.hpp; Fields::kernel_width is 0 for the box.
// - errors: batch_means.hpp. This is the batch-means estimator: between K and
//   2K complete batches (K = BinningSpec::batches), so the batch length grows
//   as (run length)/K; the open batch is not in the errors. v_z batches weigh
//   the snapshots with data in the bin; density and flux count every used
//   snapshot (an empty bin gives 0). An error with fewer than two batches is NaN.
// - automatic transient: transient.hpp; configured transient and the flow-rate
//   intervals: the comment at the top of accumulator.cpp.
// - a snapshot whose seq is not above the last one accumulated (a duplicate, or
//   one out of order) is ignored; skipped numbers add to Fields::gaps.
// - add() throws std::invalid_argument when the arrays' lengths disagree; the
//   constructor when the spec or the RunInfo cannot give a grid.
// Cost per used snapshot: box kernel O(grains + bins touched by the snapshot)
// (plus a bitmap scan, one bit per bin and per elementary cell); smooth kernels
// O(grains x support + bins). A batch closes in O(1); merging batches is
// O(K bins) once per doubling; fields() is O(K bins). Memory O(K) per bin.
#include <memory>

#include "siloflow/collector/binning_spec.hpp"
#include "siloflow/proto/fields.hpp"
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
  proto::Fields fields() const;
  std::int64_t snapshots() const;  // received so far

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace siloflow::collector
