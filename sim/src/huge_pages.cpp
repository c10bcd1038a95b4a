#include "siloflow/sim/huge_pages.hpp"

#include <sys/mman.h>

namespace siloflow::sim::detail {

void* allocate_huge(std::size_t bytes) {
  constexpr std::size_t huge = HugePageAllocator<char>::kHuge;
  const std::size_t rounded = (bytes + huge - 1) / huge * huge;
  void* p = std::aligned_alloc(huge, rounded);
  if (p == nullptr) throw std::bad_alloc();
  (void)madvise(p, rounded, MADV_HUGEPAGE);  // advice: where refused (THP off, old kernel) the pages stay 4 kB
  return p;
}

}  // namespace siloflow::sim::detail
