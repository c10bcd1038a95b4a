#pragma once
// The OpenMP thread running this code, inside a parallel region: its index and its
// team's size (0 and 1 in a build without OpenMP).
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

}  // namespace siloflow::sim
