#pragma once
// Software prefetch for the pair loop, once the grains' arrays outgrow the caches.
//
// The pair loop (forces.hpp) walks the rows of the Verlet list in order and reads, at
// once, ~20 streams: the owners' positions, velocities, spins, forces and torques (15
// arrays, in row order), the list's partners and histories (in entry order), and for
// every entry its partner's lines. In the 20,000-grain reference silo (~8 MB of arrays
// and list) they are served by the caches. From 1e5 grains on they come from memory, and
// the step cost 2.7x the reference's per particle: the processor's own prefetchers do
// not follow that many streams, and a partner far along the Morton curve (|j - i| > 512
// rows: 14 % of the entries at 1e5) misses on every one of its 15 lines. On this host a
// random read from memory costs 160-230 ns, from the caches 9-15 ns. Measured
// (docs/BENCHMARKS.md, "Large N"), 3D, one thread: at 1e5 grains 5.5-5.9e6 particle-steps/s
// without, 7.3-7.7e6 with the rows' streams prefetched, 9.6-10.6e6 with the far partners'
// lines too; at 1e6, with the huge pages (huge_pages.hpp, a few per cent of it),
// 5.7-6.5e6 before and 1.04-1.07e7 after, against 1.9-2.2e7 for the 20,000-grain reference.
//
// So the loop asks for the lines ahead of their use (kRows = 128: against 512, at 1e6 on
// one thread +10, +20, +5 % in three interleaved pairs, at 1e5 +6, +12, +32 %; on two
// threads +3, -5 % at 1e6, +4, +14 % at 1e5; 256 fell between): as it reaches row i, the
// list's entries up to row i + 2 kRows (their partner indices are then in cache when the next
// line needs them), the grains' arrays up to row i + kRows, and, for each entry of the
// rows just prefetched whose partner lies kRows or more beyond its owner (so beyond what
// the rows' prefetch will have covered when the entry is reached), that partner's lines.
// A prefetch is a hint: it changes no result. With it, the far partners' lines no longer
// cost: a throw-away build that sent 12 of each far partner's 15 lines (velocities, spins,
// forces) to its owner's ran as fast at 1e6 (three interleaved pairs), so packing a grain's
// data into fewer lines would not pay here.
//
// Below `run.prefetch_from` grains (default 50,000) it is off: where the arrays fit the
// caches the hints only cost instructions.
#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "siloflow/sim/neighbor_list.hpp"
#include "siloflow/sim/particles.hpp"

namespace siloflow::sim {

class RowPrefetch {
 public:
  static constexpr std::size_t kRows = 128;  // rows of grain arrays ahead of the loop
  static constexpr std::size_t kLine = 64;   // bytes

  // Prefetches for the rows [lo, hi) of `list` over `p`; `on` false: ahead_of does nothing.
  RowPrefetch(const Particles& p, const NeighborList& list, std::size_t lo, std::size_t hi, bool on)
      : on_(on),
        hi_(hi),
        rows_(lo),
        entries_(lo),
        arrays_{p.x.data(),  p.y.data(),  p.z.data(),  p.vx.data(), p.vy.data(), p.vz.data(), p.wx.data(), p.wy.data(),
                p.wz.data(), p.fx.data(), p.fy.data(), p.fz.data(), p.tx.data(), p.ty.data(), p.tz.data()},
        list_(list) {}

  // The loop has reached row i: ask for what the rows ahead will read. Cheap to call per
  // row; the work is done a line of rows (8) at a time.
  void ahead_of(std::size_t i) {
    if (!on_) return;
    const std::size_t te = std::min(hi_, i + 2 * kRows);
    if (te >= entries_ + kStep) {
      line_range(list_.partners(), list_.begin(entries_), list_.begin(te));
      line_range(list_.histories(), list_.begin(entries_), list_.begin(te));
      entries_ = te;
    }
    const std::size_t tr = std::min(hi_, i + kRows);
    if (tr >= rows_ + kStep) {
      for (const double* a : arrays_)
        for (std::size_t r = rows_; r < tr; r += kStep) __builtin_prefetch(a + r, 1, 3);
      for (std::size_t r = rows_; r < tr; ++r)
        for (std::uint32_t k = list_.begin(r); k < list_.end(r); ++k) {
          const std::uint32_t j = list_.partner(k);
          if (j >= r + kRows)
            for (const double* a : arrays_) __builtin_prefetch(a + j, 1, 3);
        }
      rows_ = tr;
    }
  }

 private:
  static constexpr std::size_t kStep = kLine / sizeof(double);  // rows per line of a grain array
  template <class T> static void line_range(const T* a, std::size_t from, std::size_t to) {
    const char* b = reinterpret_cast<const char*>(a);
    for (std::size_t o = from * sizeof(T); o < to * sizeof(T); o += kLine) __builtin_prefetch(b + o, 1, 3);
  }

  bool on_;
  std::size_t hi_, rows_, entries_;  // rows and list entries (by row) prefetched up to here
  const double* arrays_[15];
  const NeighborList& list_;
};

}  // namespace siloflow::sim
