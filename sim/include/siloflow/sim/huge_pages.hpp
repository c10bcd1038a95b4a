#pragma once
// The allocator of the grains' arrays and the Verlet list: blocks of 2 MB and more are
// placed on 2 MB boundaries and marked for transparent huge pages (madvise
// MADV_HUGEPAGE) before their first touch, so the kernel backs them with 2 MB pages.
//
// Why: the pair loop gathers each entry's partner from ~15 arrays, so at 1e5 grains and
// up (the arrays well beyond the caches) a gather of a far partner touches 15 pages of
// 4 kB, more than the processor's translation buffers hold; with 2 MB pages the arrays
// of 1e6 grains take ~500 entries. Measured (docs/BENCHMARKS.md, "Large N"), 3D, 1e5
// grains, one thread, with the pair loop's prefetch: 1.15-1.25e7 particle-steps/s with
// all of the process's memory on huge pages (glibc's GLIBC_TUNABLES=glibc.malloc.hugetlb=1)
// against 0.96-1.06e7 without, before this allocator; with it in place the tunable adds
// nothing (1.12, 1.08, 1.04e7 against 1.19, 1.07, 1.07e7, three pairs, 2026-12-21 night).
// At 1e5 the grain arrays (800 kB) stay below the 2 MB this allocator starts at (rounded
// up to 2 MB from 512 kB on, they gained nothing measurable);
// at 1e6 every array is on huge pages, and they gain less there: 0.89, 1.01, 1.00e7
// particle-steps/s against 0.86, 0.94, 1.03e7 with the system's huge pages switched off
// (three interleaved pairs, +4, +7, -3 %). Most of the large-N gain is the prefetch's.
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
