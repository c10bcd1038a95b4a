#pragma once
// Verlet neighbour list built with a cell list, O(N).
//
// A pair (i, j), i < j (array index), is listed when |x_i - x_j| < r_i + r_j + skin.
// The list is rebuilt when some grain has moved more than skin/2 since the last
// build (then no pair can have come into contact unseen). Each entry carries the
// tangential history xi of its contact; a rebuild carries every surviving pair's
// history over (pairs matched by index, which re-insertion keeps), except for
// grains flagged as re-inserted, whose history is cleared.
#include <cstdint>
#include <span>
#include <vector>

#include "siloflow/sim/contact_batch.hpp"
#include "siloflow/sim/particles.hpp"
#include "siloflow/sim/vec3.hpp"

namespace siloflow::sim {

class NeighborList {
 public:
  explicit NeighborList(double skin = 0.0) : skin_(skin) {}

  double skin() const { return skin_; }
  // True when a grain moved more than skin/2 since the last build (or never built).
  bool needs_rebuild(const Particles& p, int threads = 1) const;
  // Rebuilds; `fresh[i] != 0` drops the history of i's pairs (re-inserted grains). The rows
  // go on `threads` threads; the list is the same for any number.
  void build(const Particles& p, std::span<const std::uint8_t> fresh = {}, int threads = 1);

  // The grains were re-ordered (grain old goes to new_of_old[old]): the same pairs
  // under the new indices, each stored under its lower index, its history negated
  // where the two swapped order (morton.hpp); the build positions move with their
  // grains. The list stays valid without a rebuild.
  void permute(const std::vector<std::uint32_t>& new_of_old);

  // Drops grains with keep[i] == 0 (indices compacted in order), keeping the
  // history of every remaining pair; the list stays valid without a rebuild.
  void compact(const std::vector<std::uint8_t>& keep);

  std::size_t owners() const { return offsets_.empty() ? 0 : offsets_.size() - 1; }
  std::uint32_t begin(std::size_t i) const { return offsets_[i]; }
  std::uint32_t end(std::size_t i) const { return offsets_[i + 1]; }
  std::uint32_t partner(std::uint32_t k) const { return partner_[k]; }
  const std::uint32_t* partners() const { return partner_.data(); }
  // The history of entry k. The mutable form marks it held (it may become nonzero).
  Vec3& history(std::uint32_t k) {
    held_[k] = Held::maybe;
    return xi_[k];
  }
  const Vec3& history(std::uint32_t k) const { return xi_[k]; }
  // The pair loop's test for an entry that does not touch: clears its history, if it may
  // hold one. A flag per entry (1 byte, where the history is 24) says whether it may, so
  // the loop reads the histories of touching pairs only.
  void release(std::uint32_t k) {
    if (held_[k] == Held::maybe) {
      held_[k] = Held::no;
      xi_[k] = Vec3{};
    }
  }
  // The batched pair loop's distance tests (forces.hpp) over this list's arrays:
  // contact_batch.hpp's gather_touching (the touching entries of rows [i, hi) from entry k
  // on, into `b`; the others released). Returns the row to go on with and leaves k at the
  // next entry.
  std::size_t gather_touching(const Particles& p, std::size_t i, std::uint32_t& k, std::size_t hi, ContactBatch& b,
                              const GrainSizes& sizes);
  // Every entry's history, for the SIMD contact kernel (contact_batch.hpp), which reads them.
  const Vec3* histories() const { return xi_.data(); }
  std::size_t entries() const { return partner_.size(); }
  // The work of the rows, for splitting them over threads: work[i] = the summed cost of
  // rows 0 .. i-1, a listed pair costing 1 and a touching one (at the build positions)
  // kTouchCost more: the law costs several times a distance test. A function of the
  // build positions and radii only (both in checkpoints), so the split, and with it the
  // order of the force sums, is the same after a restart. Computed when first asked
  // after a build, permute, compact or restore.
  static constexpr std::uint64_t kTouchCost = 5;
  const std::vector<std::uint64_t>& work(const Particles& p);
  // Positions at the last build (empty before the first), for callers that test the
  // displacement inside a loop of their own (as needs_rebuild does).
  const Array<double>& x0() const { return x0_; }
  const Array<double>& y0() const { return y0_; }
  const Array<double>& z0() const { return z0_; }
  std::int64_t builds() const { return builds_; }

  // Raw state, for checkpoints (restart continues bit for bit).
  struct State {
    std::vector<std::uint32_t> offsets;
    Array<std::uint32_t> partner;
    Array<Vec3> xi;
    Array<double> x0, y0, z0;
    std::int64_t builds = 0;
  };
  State state() const;
  void restore(State s);

 private:
  double skin_;
  std::vector<std::uint32_t> offsets_;
  Array<std::uint32_t> partner_;  // (Array: huge pages once large, huge_pages.hpp)
  Array<Vec3> xi_;
  // held_[k]: xi_[k] may be nonzero (an enum, not a char type, so its stores do not
  // alias the doubles of the pair loop)
  enum class Held : std::uint8_t { no, maybe };
  Array<Held> held_;
  void mark_held();                  // held_ from xi_, after the histories were moved or replaced
  Array<double> x0_, y0_, z0_;       // positions at the last build
  std::vector<std::uint64_t> work_;  // work(): empty until asked after a change
  std::int64_t builds_ = 0;
  // scratch reused between builds
  std::vector<std::uint32_t> cell_of_, cell_start_, sorted_;
  struct Part {  // the rows one thread built (thread 0 builds into partner_, xi_)
    Array<std::uint32_t> partner;
    Array<Vec3> xi;
  };
  std::vector<Part> parts_;
};

}  // namespace siloflow::sim
