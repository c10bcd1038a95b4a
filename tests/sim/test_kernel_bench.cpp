// The ceiling's cluster (bench.hpp, run_kernel_bench): a face-centred cubic block of
// L x L x L cells pressed 0.1 % together, so that the half list holds exactly its
// nearest-neighbour bonds and every one is a contact. In half-lattice units the sites
// are the (X, Y, Z) in [0, 2L - 1]^3 with X + Y + Z even, and the bonds join sites one
// (1, +-1, 0)-type step apart: along each of the 6 such directions (up to sign) the
// first site ranges over (2L - 1)^2 x 2L places, half of them sites, so the block has
// 6 L (2L - 1)^2 bonds (7,098 for the default L = 7). The count holds however the grains
// are ordered, so it checks that the larger, Morton-ordered clusters keep every bond.
#include <gtest/gtest.h>

#include <cstdint>
#include <stdexcept>
#include <string>

#include "siloflow/sim/bench.hpp"

namespace {

using siloflow::sim::KernelBenchSpec;
using siloflow::sim::run_kernel_bench;

std::int64_t fcc_bonds(std::int64_t L) { return 6 * L * (2 * L - 1) * (2 * L - 1); }

TEST(KernelBench, TheDefaultClusterHoldsEveryNearestNeighbourBondOfItsFccBlock) {
  KernelBenchSpec k;
  k.seconds = 0.02;
  const auto r = run_kernel_bench(k);
  EXPECT_EQ(r.cluster_grains, 4 * 7 * 7 * 7);
  EXPECT_EQ(r.pair_loop_contacts, fcc_bonds(7));
  EXPECT_EQ(r.pair_loop_contacts, 7098);
  EXPECT_EQ(r.touching_entries, r.pair_loop_contacts);  // pressed together: every bond a contact
  EXPECT_FALSE(r.prefetch);
  EXPECT_GT(r.simd_pair_loop_contacts_per_second, 0.0);
  EXPECT_GT(r.simd_law_contacts_per_second, 0.0);
  EXPECT_GT(r.pair_loop_contacts_per_second, 0.0);
}

TEST(KernelBench, ALargerClusterIsTheNearestFccBlockWithAllItsBondsAndPrefetchesAsTheStepWould) {
  KernelBenchSpec k;
  k.seconds = 0.02;
  k.cluster_grains = 60000;  // 4 L^3 nearest: L = 25, 62,500 grains
  k.prefetch_from = 50000;
  const auto r = run_kernel_bench(k);
  EXPECT_EQ(r.cluster_grains, 4 * 25 * 25 * 25);
  EXPECT_EQ(r.pair_loop_contacts, fcc_bonds(25));
  EXPECT_EQ(r.touching_entries, r.pair_loop_contacts);
  EXPECT_TRUE(r.prefetch);
  EXPECT_GT(r.simd_pair_loop_contacts_per_second, 0.0);
  EXPECT_EQ(r.simd_law_contacts_per_second, 0.0);  // the law alone only on the default cluster
}

TEST(KernelBench, ATooSmallClusterIsRefusedNamingTheKeyAndRange) {
  KernelBenchSpec k;
  k.cluster_grains = 10;
  try {
    run_kernel_bench(k);
    FAIL() << "a 10-grain cluster was accepted";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("cluster_grains (--cluster) 10"), std::string::npos) << m;
    EXPECT_NE(m.find("[32, "), std::string::npos) << m;
  }
}

}  // namespace
