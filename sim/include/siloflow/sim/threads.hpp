#pragma once
// The OpenMP thread running this code, inside a parallel region: its index and its
// team's size (0 and 1 in a build without OpenMP); the items of n that
// `omp for schedule(static)` gives thread t of T.
#include <algorithm>
#include <cstddef>
#ifdef _OPENMP
#include <omp.h>
#endif

namespace siloflow::sim {

inline int thread_index() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

inline int team_size() {
#ifdef _OPENMP
  return omp_get_num_threads();
#else
  return 1;
#endif
}

struct ItemRange {
  std::size_t lo, hi;  // [lo, hi)
};
// libgomp's split: n / T each, the first n % T threads one more
inline ItemRange static_range(std::size_t n, std::size_t t, std::size_t T) {
  const std::size_t q = n / T, extra = n % T;
  const std::size_t lo = t * q + std::min(t, extra);
  return {lo, lo + q + (t < extra ? 1 : 0)};
}

}  // namespace siloflow::sim
