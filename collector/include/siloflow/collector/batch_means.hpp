#pragma once
// BatchMeans: standard errors of many running means at once by the batch-means
// estimator with doubling batches. Internal to the collector.
//
// Snapshots are correlated in time, so the naive s/sqrt(n) underestimates the
// error of a mean over snapshots. Batch means: consecutive snapshots form
// batches of batch_size snapshots (batch_size starts at 1). For every series i
// (e.g. one bin's v_z) each complete batch keeps (mean_b,i, n_b,i): the mean of
// the values given to series i in that batch and how many there were (a series
// may have no value in a snapshot, e.g. an empty bin). When 2K complete batches
// exist (K = BinningSpec::batches), adjacent pairs are merged,
//     n = n1 + n2,  mean = (n1 mean1 + n2 mean2) / n   (mean = 0 when n = 0),
// and batch_size doubles; so between K and 2K complete batches are kept, each
// of the same number of snapshots, and the batch length grows as (run
// length)/K: long enough, as the run grows, to outlast the correlation time
// (consistent batch means). The snapshots of the unfinished batch count in the
// running means (kept by the caller) but not in the errors.
// The standard error of series i is
//     SEM_i = sd({mean_b,i : n_b,i > 0}) / sqrt(B_i),
// sd the sample standard deviation (B_i - 1 in the denominator) over the B_i
// complete batches that have data for series i, weighted equally; NaN when
// B_i < 2. The partition only depends on the number of snapshots, so two
// BatchMeans fed the same snapshots have the same batches.
// Memory: 2K (double + int32) per series plus the open batch; end_snapshot()
// is O(1) except when a batch closes (O(series)); merging is O(K series) and
// happens once per doubling.
#include <cstdint>
#include <cstddef>
#include <vector>

namespace siloflow::collector {

class BatchMeans {
 public:
  BatchMeans() = default;
  BatchMeans(std::size_t series, int K);

  // Value x of series i in the current snapshot (at most once per series per snapshot).
  void add(std::size_t i, double x) {
    cur_sum_[i] += x;
    ++cur_n_[i];
  }
  // The current snapshot is complete: closes the batch when it holds
  // batch_size snapshots, and merges pairs when that makes 2K batches.
  void end_snapshot();

  std::size_t series() const { return series_; }
  std::int64_t batch_size() const { return batch_size_; }
  int batches() const { return nb_; }  // complete batches
  double batch_mean(int b, std::size_t i) const { return mean_[static_cast<std::size_t>(b) * series_ + i]; }
  std::int32_t batch_n(int b, std::size_t i) const { return n_[static_cast<std::size_t>(b) * series_ + i]; }
  double sem(std::size_t i) const;

 private:
  std::size_t series_ = 0;
  int K_ = 0;
  std::int64_t batch_size_ = 1, in_batch_ = 0;
  int nb_ = 0;
  std::vector<double> cur_sum_;
  std::vector<std::int32_t> cur_n_;
  std::vector<double> mean_;     // [2K][series]
  std::vector<std::int32_t> n_;  // [2K][series]
};

}  // namespace siloflow::collector
