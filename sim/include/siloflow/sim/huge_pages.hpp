#pragma once
// The allocator of the grains' arrays and the Verlet list: blocks of 2 MB and more are
// placed on 2 MB boundaries and marked for transparent huge pages (madvise
// MADV_HUGEPAGE) before their first touch, so the kernel backs them with 2 MB pages.
//
// Why: the pair loop gathers each entry's partner from ~15 arrays, so at 1e5 grains and
// up (the arrays well beyond the caches) a gather of a far partner touches 15 pages of
// 4 kB, more than the processor's translation buffers hold; with 2 MB pages the arrays
// of 1e6 grains take ~200 entries. Measured (docs/BENCHMARKS.md, "Prefetch"): at 1e5
// grains on one thread, with the pair loop's prefetch, 1.2e7 particle-steps/s on huge
// pages against 1.0e7 without.
//
// Where the system has transparent huge pages off ("never" in
// /sys/kernel/mm/transparent_hugepage/enabled) the advice is ignored and the memory is
// ordinary; where "always", the kernel would have used them anyway. Smaller blocks come
// from operator new as usual. Nothing else changes: the arrays are std::vectors.
#include <cstddef>
#include <cstdlib>
#include <new>
#include <vector>

namespace siloflow::sim {

namespace detail {
void* allocate_huge(std::size_t bytes);  // 2 MB aligned and advised; throws std::bad_alloc
}  // namespace detail

template <class T> struct HugePageAllocator {
  using value_type = T;
  static constexpr std::size_t kHuge = std::size_t{2} << 20;  // bytes: from here on, huge pages

  HugePageAllocator() = default;
  template <class U> HugePageAllocator(const HugePageAllocator<U>&) {}

  T* allocate(std::size_t n) {
    const std::size_t bytes = n * sizeof(T);
    if (bytes < kHuge) return static_cast<T*>(::operator new(bytes));
    return static_cast<T*>(detail::allocate_huge(bytes));
  }
  void deallocate(T* p, std::size_t n) {
    if (n * sizeof(T) < kHuge)
      ::operator delete(p);
    else
      std::free(p);
  }
  template <class U> bool operator==(const HugePageAllocator<U>&) const { return true; }
};

// A per-grain or per-entry array of the engine.
template <class T> using Array = std::vector<T, HugePageAllocator<T>>;

}  // namespace siloflow::sim
