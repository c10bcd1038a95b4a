#include "siloflow/collector/batch_means.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace siloflow::collector {

BatchMeans::BatchMeans(std::size_t series, int K) : series_(series), K_(K) {
  if (K < 1) throw std::invalid_argument("BatchMeans: K must be >= 1");
  cur_sum_.assign(series, 0.0);
  cur_n_.assign(series, 0);
  mean_.assign(2 * static_cast<std::size_t>(K) * series, 0.0);
  n_.assign(2 * static_cast<std::size_t>(K) * series, 0);
}

void BatchMeans::end_snapshot() {
  if (++in_batch_ < batch_size_) return;
  const std::size_t S = series_;
  double* m = mean_.data() + static_cast<std::size_t>(nb_) * S;
  std::int32_t* n = n_.data() + static_cast<std::size_t>(nb_) * S;
  for (std::size_t i = 0; i < S; ++i) {
    n[i] = cur_n_[i];
    m[i] = cur_n_[i] > 0 ? cur_sum_[i] / cur_n_[i] : 0.0;
    cur_sum_[i] = 0.0;
    cur_n_[i] = 0;
  }
  in_batch_ = 0;
  if (++nb_ < 2 * K_) return;
  for (int j = 0; j < K_; ++j) {
    const double* m1 = mean_.data() + static_cast<std::size_t>(2 * j) * S;
    const double* m2 = m1 + S;
    const std::int32_t* n1 = n_.data() + static_cast<std::size_t>(2 * j) * S;
    const std::int32_t* n2 = n1 + S;
    double* mo = mean_.data() + static_cast<std::size_t>(j) * S;
    std::int32_t* no = n_.data() + static_cast<std::size_t>(j) * S;
    for (std::size_t i = 0; i < S; ++i) {
      const std::int32_t nn = n1[i] + n2[i];
      const double mm = nn > 0 ? (n1[i] * m1[i] + n2[i] * m2[i]) / nn : 0.0;
      no[i] = nn;
      mo[i] = mm;
    }
  }
  nb_ = K_;
  batch_size_ *= 2;
}

double BatchMeans::sem(std::size_t i) const {
  int B = 0;
  double mean = 0;
  for (int b = 0; b < nb_; ++b)
    if (batch_n(b, i) > 0) {
      ++B;
      mean += (batch_mean(b, i) - mean) / B;
    }
  if (B < 2) return std::numeric_limits<double>::quiet_NaN();
  double ss = 0;
  for (int b = 0; b < nb_; ++b)
    if (batch_n(b, i) > 0) {
      const double e = batch_mean(b, i) - mean;
      ss += e * e;
    }
  return std::sqrt(ss / (B - 1) / B);
}

}  // namespace siloflow::collector
