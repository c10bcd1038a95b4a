// The analyzer as a user runs it: a synthetic study with known g lambda, k2,
// a_eff(0,0) = -g (recorded to HDF5, replayed by `siloflow replay` into a real
// `siloflow collect`), analysed live by a real `siloflow analyze` process; the
// same recording analysed with `analyze --from` gives the same report and the
// plots; a converged run's real sim is told to stop.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "analyzer/synthetic.hpp"
#include "siloflow/collector/recording.hpp"
#include "support/pipeline.hpp"
#include "support/process.hpp"
#include "support/report.hpp"

namespace siloflow {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test::collector_ready;
using test::eventually;
using test::expect_no_nan;
using test::Place;
using test::Process;
using test::read_json;

void expect_within(const json& r, const char* key, double truth, double sigmas = 4) {
  ASSERT_TRUE(r[key].is_number()) << key << " is null: " << r["notes"].dump();
  const std::string ek = std::string(key) + "_err";
  ASSERT_TRUE(r[ek].is_number()) << ek;
  EXPECT_LT(std::fabs(r[key].get<double>() - truth), sigmas * r[ek].get<double>())
      << key << " = " << r[key] << " +- " << r[ek] << ", truth " << truth;
}

// numbers equal to 1e-12 relative, recursively; `generated` and `source` may differ
void expect_same(const json& a, const json& b, const std::string& where) {
  if (where == ".generated" || where == ".source") return;
  ASSERT_EQ(a.type(), b.type()) << where;
  if (a.is_number()) {
    const double x = a.get<double>(), y = b.get<double>();
    EXPECT_LE(std::fabs(x - y), 1e-12 * std::max(std::fabs(x), std::fabs(y))) << where << ": " << x << " vs " << y;
  } else if (a.is_object()) {
    for (auto it = a.begin(); it != a.end(); ++it) {
      ASSERT_TRUE(b.contains(it.key())) << where << "." << it.key();
      expect_same(*it, b[it.key()], where + "." + it.key());
    }
  } else if (a.is_array()) {
    ASSERT_EQ(a.size(), b.size()) << where;
    for (std::size_t i = 0; i < a.size(); ++i) expect_same(a[i], b[i], where + "[" + std::to_string(i) + "]");
  } else {
    EXPECT_EQ(a, b) << where;
  }
}

TEST(AnalyzePipeline, SyntheticStudyLiveFromReplayAndFromTheRecording) {
  Place p("analyze");
  analyzer::testing::SyntheticStudy st;  // 2D: g lambda 48.7, k2 0.1
  st.noise = 0.15;
  const std::vector<double> radii{8, 14, 22};
  {
    collector::Recorder rec(p.path("synthetic.h5"));
    for (std::size_t i = 0; i < radii.size(); ++i) st.stream(radii[i] * st.d, 17 + i, rec);
    rec.close();
  }
  zmq::context_t ctx;
  Process col(p.collect_args(p.path("live.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(30, [&] { return collector_ready(ctx, p); })) << col.output();
  Process an({"analyze", "--fields", p.fields, "--requests", p.requests, "--out", p.path("live"), "--exit-after-runs",
              "3", "--set", "analyze.update_seconds=0.3"},
             p.path("analyze.log"));
  Process rep({"replay", p.path("synthetic.h5"), "--to", p.listen}, p.path("replay.log"));
  ASSERT_EQ(rep.wait(120), 0) << rep.output();
  ASSERT_EQ(an.wait(120), 0) << an.output();
  const std::string out = an.output();
  EXPECT_NE(out.find("g lambda ="), std::string::npos) << "the live table";
  EXPECT_NE(out.find("synthetic-R14"), std::string::npos) << out;
  col.signal(SIGINT);
  ASSERT_EQ(col.wait(30), 0) << col.output();

  const json live = read_json(p.path("live/report.json"));
  expect_no_nan(live, "report");
  for (const char* k : {"dim", "d", "runs", "g_lambda", "g_lambda_err", "k2", "k2_err", "collapse_chi2_per_dof",
                        "beverloo_C", "beverloo_k", "C1"})
    EXPECT_TRUE(live.contains(k)) << k;
  EXPECT_EQ(live["dim"], 2);
  EXPECT_DOUBLE_EQ(live["d"].get<double>(), st.d);
  ASSERT_EQ(live["runs"].size(), 3u);
  for (const auto& r : live["runs"]) {
    for (const char* k : {"R", "v0", "v0_err", "W", "W_err", "a_eff00_over_g", "snapshots"})
      EXPECT_TRUE(r.contains(k)) << k;
    const double R = r["R"].get<double>();
    expect_within(r, "v0", st.v0(R));
    expect_within(r, "W", st.W(R));
    expect_within(r, "W_profile", st.W(R));
    expect_within(r, "a_eff00_over_g", -1.0);
    EXPECT_EQ(r["snapshots"], st.snapshots);
    EXPECT_TRUE(r["ended"].get<bool>());
  }
  expect_within(live, "g_lambda", st.g_lambda);
  expect_within(live, "k2", st.k2);
  expect_within(live, "collapse_k2", st.k2);
  expect_within(live, "C1", st.C1());
  EXPECT_GT(live["collapse_chi2_per_dof"].get<double>(), 0.7);
  EXPECT_LT(live["collapse_chi2_per_dof"].get<double>(), 1.4);
  EXPECT_TRUE(live["beverloo_C"].is_number() && live["beverloo_k"].is_number());

  // the recording of the live run, analysed offline: the same report
  Process from({"analyze", "--from", p.path("live.h5"), "--out", p.path("from"), "--set", "binning.transient_time=0"},
               p.path("from.log"));
  ASSERT_EQ(from.wait(120), 0) << from.output();
  const json again = read_json(p.path("from/report.json"));
  expect_same(live, again, "");
  // and the plots, PNG and SVG
  for (const char* f : {"v0sq_vs_R", "vz_vs_r", "vz_vs_z", "vz_maps", "aeff_vs_z", "W_vs_R", "k2_scan"})
    for (const char* ext : {".png", ".svg"}) {
      const auto path = p.path(std::string("from/") + f + ext);
      EXPECT_TRUE(fs::exists(path) && fs::file_size(path) > 1000) << path << "\n" << from.output();
    }
  const json fields = read_json(p.path("from/fields.json"));
  EXPECT_EQ(fields["runs"].size(), 3u);

  // analyze.runs: two of the three runs, and their v0 as in the whole study's report
  Process two({"analyze", "--from", p.path("live.h5"), "--out", p.path("two"), "--set", "binning.transient_time=0",
               "--set", "analyze.plots=false", "--set", "analyze.runs=[\"synthetic-R8\", \"synthetic-R22\"]"},
              p.path("two.log"));
  ASSERT_EQ(two.wait(120), 0) << two.output();
  const json sub = read_json(p.path("two/report.json"));
  ASSERT_EQ(sub["runs"].size(), 2u);
  EXPECT_EQ(sub["runs"][0]["run_id"], "synthetic-R8");
  EXPECT_EQ(sub["runs"][1]["run_id"], "synthetic-R22");
  EXPECT_EQ(sub["runs"][1]["v0"], again["runs"][2]["v0"]);
  // the same three runs recorded in two files (a radius added later by another study),
  // analysed together: the same report as from the one recording; a run in both is taken
  // from the last file given
  {
    collector::Recorder a(p.path("first.h5")), b(p.path("added.h5"));
    for (std::size_t i = 0; i < radii.size(); ++i) st.stream(radii[i] * st.d, 17 + i, i < 2 ? a : b);
    a.close();
    b.close();
  }
  Process one({"analyze", "--from", p.path("synthetic.h5"), "--out", p.path("one"), "--set", "analyze.plots=false"},
              p.path("one.log"));
  Process both({"analyze", "--from", p.path("first.h5"), "--from", p.path("added.h5"), "--out", p.path("both"), "--set",
                "analyze.plots=false"},
               p.path("both.log"));
  ASSERT_EQ(one.wait(120), 0) << one.output();
  ASSERT_EQ(both.wait(120), 0) << both.output();
  const json whole = read_json(p.path("one/report.json")), joined = read_json(p.path("both/report.json"));
  ASSERT_EQ(joined["runs"].size(), 3u);
  expect_same(whole, joined, "");
  EXPECT_NE(joined["source"].get<std::string>().find("added.h5"), std::string::npos) << joined["source"];
  Process twice({"analyze", "--from", p.path("first.h5"), "--from", p.path("synthetic.h5"), "--out", p.path("twice"),
                 "--set", "analyze.plots=false"},
                p.path("twice.log"));
  ASSERT_EQ(twice.wait(120), 0) << twice.output();
  EXPECT_NE(twice.output().find("run synthetic-R8 is in " + p.path("first.h5") + " and in " + p.path("synthetic.h5") +
                                ": taken from " + p.path("synthetic.h5")),
            std::string::npos)
      << twice.output();
  const json retaken = read_json(p.path("twice/report.json"));
  ASSERT_EQ(retaken["runs"].size(), 3u);
  EXPECT_EQ(retaken["runs"][0]["run_id"], "synthetic-R8");

  Process wrong(
      {"analyze", "--from", p.path("live.h5"), "--out", p.path("wrong"), "--set", "analyze.runs=[\"synthetic-R9\"]"},
      p.path("wrong.log"));
  EXPECT_EQ(wrong.wait(60), 1);
  EXPECT_NE(wrong.output().find("analyze.runs: synthetic-R9 is not in"), std::string::npos) << wrong.output();
}

TEST(AnalyzePipeline, BadInputGivesOneLineErrors) {
  Place p("analyze_bad");
  Process missing({"analyze", "--from", p.path("nope.h5"), "--out", p.path("o")}, p.path("a.log"));
  EXPECT_EQ(missing.wait(30), 1);
  EXPECT_NE(missing.output().find("nope.h5"), std::string::npos) << missing.output();
  Process badkey({"analyze", "--set", "analyze.derivative_degree=7"}, p.path("b.log"));
  EXPECT_EQ(badkey.wait(30), 1);
  EXPECT_NE(badkey.output().find("analyze.derivative_degree = 7: must be 1, 2 or 3"), std::string::npos)
      << badkey.output();
  Process unknown({"analyze", "--set", "analyze.no_such_key=1"}, p.path("c.log"));
  EXPECT_EQ(unknown.wait(30), 1);
  EXPECT_NE(unknown.output().find("analyze.no_such_key: unknown key"), std::string::npos) << unknown.output();
}

// A real sim, its collector and an analyzer told to stop converged runs: with
// loose thresholds the run converges within its first snapshots, the analyzer
// sends the control, and the sim ends the run as "stopped" long before its
// discharge time.
TEST(AnalyzePipeline, ConvergedRunIsToldToStop) {
  Place p("analyze_stop");
  zmq::context_t ctx;
  auto cargs = p.collect_args(p.path("rec.h5"));
  cargs.insert(cargs.end(), {"--set", "binning.field_every=2"});  // field updates every 2 snapshots
  Process col(cargs, p.path("collect.log"));
  ASSERT_TRUE(eventually(30, [&] { return collector_ready(ctx, p); })) << col.output();
  Process an({"analyze",
              "--fields",
              p.fields,
              "--requests",
              p.requests,
              "--out",
              "",
              "--stop-converged",
              "--control-key",
              p.path("rec.h5.control-key"),
              "--exit-after-runs",
              "1",
              "--set",
              "analyze.update_seconds=0.2",
              "--set",
              "analyze.v0_rel_err=10",
              "--set",
              "analyze.W_rel_err=10",
              "--set",
              "analyze.min_batches=2",
              "--set",
              "analyze.min_snapshots=2"},
             p.path("analyze.log"));
  Process sim(test::sim_args(p.listen, "run-stop", 300, 4, 50, 20.0), p.path("sim.log"));
  ASSERT_EQ(sim.wait(300), 0) << sim.output();
  ASSERT_EQ(an.wait(60), 0) << an.output();
  EXPECT_NE(an.output().find("told its sim to stop"), std::string::npos) << an.output();
  EXPECT_EQ(an.output().find("cannot read it now"), std::string::npos) << an.output();
  col.signal(SIGINT);
  ASSERT_EQ(col.wait(30), 0);
  collector::RecordingReader rec(p.path("rec.h5"));
  const auto end = rec.run_end("run-stop");
  ASSERT_TRUE(end);
  EXPECT_EQ(end->reason, "stopped");
  EXPECT_LT(end->discharge_time, 10.0) << "stopped long before the 20 s asked for";
}

// --stop-converged with a control-key file that is not there: said at the start (every
// stop would be refused by the collector), not only once a run converges.
TEST(AnalyzePipeline, AMissingControlKeyIsWarnedAtTheStart) {
  Place p("analyze_nokey");
  Process an({"analyze", "--fields", p.fields, "--requests", p.requests, "--out", "", "--stop-converged",
              "--control-key", p.path("no-such.control-key"), "--exit-when-idle", "1"},
             p.path("analyze.log"));
  an.wait(60);
  EXPECT_NE(an.output().find("--control-key " + p.path("no-such.control-key") + ": cannot read it now"),
            std::string::npos)
      << an.output();
}

}  // namespace
}  // namespace siloflow
