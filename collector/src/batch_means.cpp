#include "siloflow/collector/batch_means.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace siloflow::collector {

BatchMeans::BatchMeans(std::size_t series, int K, bool dense, std::int64_t first_batch_size)
    : series_(series), K_(K), dense_(dense), batch_size_(first_batch_size) {
  if (K < 1) throw std::invalid_argument("BatchMeans: K must be >= 1");
  if (first_batch_size < 1) throw std::invalid_argument("BatchMeans: first_batch_size must be >= 1");
  sums_.assign(2 * static_cast<std::size_t>(K) * series, 0.0);
  if (!dense) counts_.assign(2 * static_cast<std::size_t>(K) * series, 0);
}

void BatchMeans::close_batch() {
  in_batch_ = 0;
  if (++nb_ < 2 * K_) return;  // the next slot is still zero
  const std::size_t S = series_;
  for (int j = 0; j < K_; ++j) {
    const double* s1 = sums_.data() + static_cast<std::size_t>(2 * j) * S;
    const double* s2 = s1 + S;
    double* so = sums_.data() + static_cast<std::size_t>(j) * S;
    for (std::size_t i = 0; i < S; ++i) so[i] = s1[i] + s2[i];
    if (!dense_) {
      const std::int32_t* n1 = counts_.data() + static_cast<std::size_t>(2 * j) * S;
      const std::int32_t* n2 = n1 + S;
      std::int32_t* no = counts_.data() + static_cast<std::size_t>(j) * S;
      for (std::size_t i = 0; i < S; ++i) no[i] = n1[i] + n2[i];
    }
  }
  const std::size_t from = static_cast<std::size_t>(K_) * S;
  std::fill(sums_.begin() + static_cast<std::ptrdiff_t>(from), sums_.end(), 0.0);
  if (!dense_) std::fill(counts_.begin() + static_cast<std::ptrdiff_t>(from), counts_.end(), 0);
  nb_ = K_;
  batch_size_ *= 2;
}

double BatchMeans::cov_of_means(std::size_t i, std::size_t j) const {
  int B = 0;
  double ma = 0, mc = 0;
  for (int b = 0; b < nb_; ++b)
    if (batch_n(b, i) > 0 && batch_n(b, j) > 0) {
      ++B;
      ma += (batch_mean(b, i) - ma) / B;
      mc += (batch_mean(b, j) - mc) / B;
    }
  if (B < 2) return std::numeric_limits<double>::quiet_NaN();
  double s = 0;
  for (int b = 0; b < nb_; ++b)
    if (batch_n(b, i) > 0 && batch_n(b, j) > 0) s += (batch_mean(b, i) - ma) * (batch_mean(b, j) - mc);
  return s / (B - 1) / B;
}

BatchMeans::Summary BatchMeans::summary(std::size_t i) const {
  Summary out{0.0, 0, std::numeric_limits<double>::quiet_NaN()};
  int B = 0;
  double mean = 0;
  for (int b = 0; b < nb_; ++b) {
    const std::int64_t n = batch_n(b, i);
    out.sum += batch_sum(b, i);
    out.n += n;
    if (n > 0) {
      ++B;
      mean += (batch_mean(b, i) - mean) / B;
    }
  }
  // the open batch: in the totals only
  out.sum += batch_sum(nb_, i);
  out.n += dense_ ? in_batch_ : counts_[static_cast<std::size_t>(nb_) * series_ + i];
  if (B < 2) return out;
  double ss = 0;
  for (int b = 0; b < nb_; ++b)
    if (batch_n(b, i) > 0) {
      const double e = batch_mean(b, i) - mean;
      ss += e * e;
    }
  out.sem = std::sqrt(ss / (B - 1) / B);
  return out;
}

}  // namespace siloflow::collector
