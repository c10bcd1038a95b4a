// The memory-side speed-ups of large runs must change no result:
// - the pair loop's prefetch (prefetch.hpp, run.prefetch_from): a discharging silo run
//   with it on from the first grain and with it off ends bit for bit the same, on one
//   thread and on two, in the SIMD loop and in the scalar one;
// - the arrays' allocator (huge_pages.hpp): a large array starts on a 2 MB boundary and
//   its mapping carries the huge-page advice (smaps "hg"), a small one is ordinary memory.
#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "siloflow/sim/deposit.hpp"
#include "siloflow/sim/huge_pages.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/spec.hpp"

namespace {

using siloflow::sim::SimSpec;
using siloflow::sim::Simulation;

// ~3,000 grains: several times RowPrefetch::kRows rows, so the rows' sweep, the list's and
// the far partners' prefetches all run.
SimSpec silo(int threads, bool simd, std::int64_t prefetch_from) {
  SimSpec s;
  s.geometry.kind = siloflow::sim::GeometryKind::silo;
  s.geometry.dim = 3;
  s.geometry.silo_radius_d = 7.0;
  s.geometry.aperture_radius_d = 2.5;
  s.particles.count = 3000;
  s.particles.diameter = 1e-3;
  s.material.particle = {7.2e7, 0.2, 2500.0};
  s.material.wall = s.material.particle;
  s.run.threads = threads;
  s.run.simd = simd;
  s.run.prefetch_from = prefetch_from;
  s.run.dt = siloflow::sim::safe_time_step(s);
  return s;
}

void expect_same_run(int threads, bool simd) {
  const SimSpec on = silo(threads, simd, 0), off = silo(threads, simd, 1000000000);
  std::mt19937_64 rng(5);
  const auto grains = siloflow::sim::deposit_silo(on, rng);
  ASSERT_GT(grains.size(), 2000u);
  Simulation a(on, grains, /*aperture_open=*/true), b(off, grains, /*aperture_open=*/true);
  a.run_steps(1500);
  b.run_steps(1500);
  ASSERT_GT(a.neighbor_list().builds(), 1) << "the run should rebuild its list (grains moving)";
  const auto &p = a.particles(), &q = b.particles();
  ASSERT_EQ(p.size(), q.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    ASSERT_EQ(p.id[i], q.id[i]) << "grain " << i;
    ASSERT_EQ(p.x[i], q.x[i]) << "grain " << i;
    ASSERT_EQ(p.y[i], q.y[i]) << "grain " << i;
    ASSERT_EQ(p.z[i], q.z[i]) << "grain " << i;
    ASSERT_EQ(p.vz[i], q.vz[i]) << "grain " << i;
    ASSERT_EQ(p.wx[i], q.wx[i]) << "grain " << i;
  }
  EXPECT_EQ(a.counters().crossed, b.counters().crossed);
}

TEST(Prefetch, ChangesNoResultOneThreadSimd) { expect_same_run(1, true); }
TEST(Prefetch, ChangesNoResultTwoThreadsSimd) { expect_same_run(2, true); }
TEST(Prefetch, ChangesNoResultScalarLoop) { expect_same_run(1, false); }

// The flags of the mapping that holds address p (smaps' VmFlags line), or "".
std::string vm_flags_of(const void* p) {
  const auto at = reinterpret_cast<std::uintptr_t>(p);
  std::ifstream in("/proc/self/smaps");
  std::string line;
  bool inside = false;
  while (std::getline(in, line)) {
    std::uintptr_t lo = 0, hi = 0;
    char dash = 0;
    std::istringstream head(line);
    if (head >> std::hex >> lo >> dash >> hi && dash == '-') {
      inside = at >= lo && at < hi;
      continue;
    }
    if (inside && line.rfind("VmFlags:", 0) == 0) return line;
  }
  return "";
}

TEST(HugePages, LargeArraysAreAlignedAndAdvised) {
  if (!std::ifstream("/sys/kernel/mm/transparent_hugepage/enabled"))
    GTEST_SKIP() << "this kernel has no transparent huge pages (the advice is refused, the memory ordinary)";
  siloflow::sim::Array<double> big(1 << 20, 1.0);  // 8 MB
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(big.data()) % (2u << 20), 0u) << "on a 2 MB boundary";
  const std::string flags = vm_flags_of(big.data());
  ASSERT_FALSE(flags.empty()) << "no mapping found in /proc/self/smaps";
  EXPECT_NE((flags + " ").find(" hg "), std::string::npos) << "huge-page advice missing: " << flags;
  big.resize(3 << 20, 2.0);  // grown: moved to a new block, advised again
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(big.data()) % (2u << 20), 0u);
  EXPECT_EQ(big[0], 1.0);
  EXPECT_EQ(big.back(), 2.0);
  siloflow::sim::Array<double> small(1000, 3.0);  // 8 kB: operator new, as any vector
  EXPECT_EQ(small[999], 3.0);
}

}  // namespace
