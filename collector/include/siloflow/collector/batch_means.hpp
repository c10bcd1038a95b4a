#pragma once
// BatchMeans: standard errors of many running means at once by the batch-means
// estimator with doubling batches. Internal to the collector.
//
// Snapshots are correlated in time, so the naive s/sqrt(n) underestimates the
// error of a mean over snapshots. Batch means: consecutive snapshots form
// batches of batch_size snapshots (batch_size starts at first_batch_size, 1 by
// default; BinningSpec::min_batch_time sets it so that no batch is shorter than
// a correlation time known in advance). For every series i
// (e.g. one bin's v_z) each batch keeps (sum_b,i, n_b,i): the plain sum of the
// values given to series i in that batch and how many there were (a series may
// have no value in a snapshot, e.g. an empty bin). A dense store (dense = true)
// keeps no counts: every snapshot counts for every series (a series given no
// value in a snapshot had the value 0), so n_b,i = batch_size. The batch mean is
//     mean_b,i = sum_b,i / n_b,i   (0 when n_b,i = 0).
// When 2K complete batches exist (K = BinningSpec::batches), adjacent pairs are
// merged, sum = sum1 + sum2, n = n1 + n2, and batch_size doubles; so between K
// and 2K complete batches are kept, each of the same number of snapshots, and
// the batch length grows as (run length)/K: long enough, as the run grows, to
// outlast the correlation time (consistent batch means). The open (unfinished)
// batch is kept in the same store (slot batches()); it counts in the totals
// (summary().sum, .n: every snapshot so far) but not in the errors.
// The standard error of series i is
//     SEM_i = sd({mean_b,i : n_b,i > 0}) / sqrt(B_i),
// sd the sample standard deviation (B_i - 1 in the denominator) over the B_i
// complete batches that have data for series i, weighted equally; NaN when
// B_i < 2. The partition only depends on the number of snapshots, so two
// BatchMeans fed the same snapshots have the same batches (and, the sums being
// formed in the same order, bit-identical results).
// Memory: 2K sums (double) per series, plus 2K counts (int32) unless dense.
// add() and end_snapshot() are O(1) (a batch closes by moving to the next,
// zeroed, slot); merging is O(K series) and happens once per doubling;
// summary() and sem() are O(K).
#include <cstddef>
#include <cstdint>
#include <vector>

namespace siloflow::collector {

class BatchMeans {
 public:
  BatchMeans() = default;
  BatchMeans(std::size_t series, int K, bool dense = false, std::int64_t first_batch_size = 1);

  // Value x of series i in the current snapshot (at most once per series per snapshot).
  void add(std::size_t i, double x) {
    const std::size_t k = static_cast<std::size_t>(nb_) * series_ + i;
    sums_[k] += x;
    if (!dense_) ++counts_[k];
  }
  // The open batch's sums and counts (counts: nullptr when dense), for callers
  // that add many series at once: open_sums()[i] += x (and ++open_counts()[i])
  // is add(i, x). Valid until the next end_snapshot().
  double* open_sums() { return sums_.data() + static_cast<std::size_t>(nb_) * series_; }
  std::int32_t* open_counts() { return dense_ ? nullptr : counts_.data() + static_cast<std::size_t>(nb_) * series_; }
  // Slot b's sums, b = 0 .. batches() (b = batches(): the open batch).
  double* sums(int b) { return sums_.data() + static_cast<std::size_t>(b) * series_; }
  // The current snapshot is complete: closes the batch when it holds
  // batch_size snapshots, and merges pairs when that makes 2K batches.
  void end_snapshot() {
    if (++in_batch_ < batch_size_) return;
    close_batch();
  }

  std::size_t series() const { return series_; }
  bool dense() const { return dense_; }
  std::int64_t batch_size() const { return batch_size_; }
  int batches() const { return nb_; }                                       // complete batches
  std::int64_t snapshots() const { return nb_ * batch_size_ + in_batch_; }  // all, the open batch's included
  double batch_sum(int b, std::size_t i) const { return sums_[static_cast<std::size_t>(b) * series_ + i]; }
  std::int64_t batch_n(int b, std::size_t i) const {
    return dense_ ? batch_size_ : counts_[static_cast<std::size_t>(b) * series_ + i];
  }
  double batch_mean(int b, std::size_t i) const {
    const std::int64_t n = batch_n(b, i);
    return n > 0 ? batch_sum(b, i) / static_cast<double>(n) : 0.0;
  }

  struct Summary {
    double sum;      // sum of series i's values over every snapshot (open batch included)
    std::int64_t n;  // how many values that is
    double sem;      // SEM_i over the complete batches (NaN when B_i < 2)
  };
  Summary summary(std::size_t i) const;
  double sem(std::size_t i) const { return summary(i).sem; }
  // Covariance of the means of series i and j by the same estimator: over the
  // B complete batches where both have data, sum (a_b - a)(c_b - c) / ((B - 1) B);
  // NaN when B < 2. cov(i, i) = sem(i)^2 when i has data in every batch.
  double cov_of_means(std::size_t i, std::size_t j) const;

 private:
  void close_batch();

  std::size_t series_ = 0;
  int K_ = 0;
  bool dense_ = false;
  std::int64_t batch_size_ = 1, in_batch_ = 0;
  int nb_ = 0;
  std::vector<double> sums_;          // [2K][series]; slot nb_ is the open batch
  std::vector<std::int32_t> counts_;  // [2K][series]; empty when dense
};

}  // namespace siloflow::collector
