#include "siloflow/collector/transient.hpp"

#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace siloflow::collector {

TransientDetector::TransientDetector(int window) : w_(window) {
  if (window < 1) throw std::invalid_argument("TransientDetector: window must be >= 1");
  ring_.assign(2 * static_cast<std::size_t>(window), 0);
}

bool TransientDetector::add(std::int64_t crossed) {
  if (done_) return false;
  const std::size_t L = ring_.size();
  ring_[static_cast<std::size_t>(seen_ % static_cast<std::int64_t>(L))] = crossed;
  ++seen_;
  if (seen_ < static_cast<std::int64_t>(L)) return false;
  // ring slot of the oldest of the last 2w counts is seen_ % L
  std::int64_t n1 = 0, n2 = 0;
  for (std::size_t k = 0; k < L; ++k) {
    const std::int64_t c = ring_[(static_cast<std::size_t>(seen_ % static_cast<std::int64_t>(L)) + k) % L];
    (k < static_cast<std::size_t>(w_) ? n1 : n2) += c;
  }
  const std::int64_t sum = n1 + n2;
  if (sum > 0 && static_cast<double>(std::llabs(n1 - n2)) <= 2 * std::sqrt(static_cast<double>(sum))) {
    done_ = true;
    return true;
  }
  return false;
}

}  // namespace siloflow::collector
