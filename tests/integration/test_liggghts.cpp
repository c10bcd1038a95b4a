// A study whose runs are real LIGGGHTS 3.8 (Debian's liggghts) under `mpirun -np 2`:
// the shipped input studies/external/liggghts-silo.in fills, settles and discharges a
// small 3D silo (2,500 grains, H = 7 d, R = 3 d) while `siloflow attach` follows its dump
// into the study's collector; the analyzer finds the run converged and LIGGGHTS is
// stopped; the report equals `analyze --from` of the recording. Skipped, saying so,
// where LIGGGHTS or mpirun is not installed (scripts/setup.sh --tests installs both).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "siloflow/collector/recording.hpp"
#include "support/pipeline.hpp"
#include "support/process.hpp"
#include "support/report.hpp"

namespace siloflow {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test::pids_with_argument;
using test::Place;
using test::Process;
using test::read_json;

bool on_path(const std::string& program) {
  std::istringstream dirs(std::getenv("PATH") ? std::getenv("PATH") : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':'))
    if (::access((fs::path(dir) / program).c_str(), X_OK) == 0) return true;
  return false;
}

std::string text_of(const std::string& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(Liggghts, StudyRunsLiggghtsUnderMpiStopsItOnceConvergedAndItsRecordingGivesTheSameReport) {
  if (!on_path("liggghts") || !on_path("mpirun"))
    GTEST_SKIP() << "LIGGGHTS or mpirun is not installed (apt-get install -y liggghts openmpi-bin; "
                    "scripts/setup.sh --tests installs them): the real-LIGGGHTS study is not tested here";
  Place p("liggghts");
  const std::string out = p.path("study"), cfg = p.path("lig.toml");
  std::ofstream(cfg) << "[study]\nname = \"lig\"\nengine = \"liggghts\"\nradii_d = [3]\ndischarge_time = 1.0\n"
                        "[external]\ninput = \"" SILOFLOW_SOURCE_DIR
                        "/studies/external/liggghts-silo.in\"\n"
                        "mpi_ranks = 2\nsilo_radius_d = 7\ndt = 5e-6\nvars = [\"N=2500\", \"dump_every=500\"]\n"
                        "[analyze]\nv0_rel_err = 0.1\nW_rel_err = 0.1\nmin_batches = 8\nmin_snapshots = 40\n"
                        "[binning]\ntransient_time = 0.05\nmin_batch_time = 0.01\n";
  Process st({"study", "--config", cfg, "--out", out, "--http", "off"}, p.path("study.log"));
  ASSERT_EQ(st.wait(900), 0) << st.output() << text_of(out + "/logs/lig-R3.log")
                             << text_of(out + "/runs/lig-R3/engine.log");
  const std::string engine = text_of(out + "/runs/lig-R3/engine.log");
  EXPECT_NE(engine.find("2 by 1 by 1 MPI processor grid"), std::string::npos) << "not on 2 ranks:\n" << engine;
  EXPECT_NE(engine.find("SILO open"), std::string::npos) << engine;
  EXPECT_EQ(engine.find("SILO end"), std::string::npos) << "LIGGGHTS ran to its time limit: not stopped";
  EXPECT_TRUE(fs::exists(out + "/runs/lig-R3/plate.stl"));
  // the views' progress: attach's (starting, then discharge t of 1 s, then done)
  EXPECT_EQ(read_json(out + "/progress/lig-R3.json")["phase"], "done");

  // stopped once converged, before the 1 s limit, every frame it streamed recorded
  collector::RecordingReader rec(out + "/recording.h5");
  ASSERT_EQ(rec.run_ids(), std::vector<std::string>{"lig-R3"});
  const auto end = rec.run_end("lig-R3");
  ASSERT_TRUE(end);
  EXPECT_EQ(end->reason, "stopped");
  EXPECT_EQ(static_cast<std::int64_t>(rec.snapshots("lig-R3")), end->snapshots);
  EXPECT_GE(end->snapshots, 40);
  EXPECT_LT(end->time, 0.9) << "the run was not stopped on convergence";
  test::expect_contiguous(rec, "lig-R3");

  const json r = read_json(out + "/report.json");
  ASSERT_EQ(r["runs"].size(), 1u);
  const json run = r["runs"][0];
  EXPECT_TRUE(run["ended"].get<bool>());
  EXPECT_TRUE(run["converged"].get<bool>()) << run.dump();
  EXPECT_LT(run["v0"].get<double>(), 0) << run.dump();
  EXPECT_GT(run["W"].get<double>(), 0) << run.dump();
  EXPECT_LE(run["W_err"].get<double>(), 0.1 * run["W"].get<double>()) << run.dump();
  EXPECT_TRUE(pids_with_argument(out).empty()) << "a process of the study (LIGGGHTS?) outlived it";

  // the recording, analysed again, gives the same report
  Process again({"analyze", "--from", out + "/recording.h5", "--out", p.path("again"), "--set",
                 "binning.transient_time=0.05", "--set", "binning.min_batch_time=0.01", "--set", "analyze.plots=false"},
                p.path("again.log"));
  ASSERT_EQ(again.wait(120), 0) << again.output();
  const json q = read_json(p.path("again/report.json"))["runs"][0];
  for (const char* k : {"v0", "v0_err", "W", "W_err", "a_eff00_over_g", "snapshots"})
    EXPECT_NEAR(q[k].get<double>(), run[k].get<double>(), 1e-12 * std::fabs(run[k].get<double>())) << k;
}

}  // namespace
}  // namespace siloflow
