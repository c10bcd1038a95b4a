// The pipeline as a user runs it: real `siloflow sim`, `collect`, `replay` and
// `import-dump` processes talking ZeroMQ over ipc on this machine, recording real
// HDF5 files. Processes are synchronised by handshakes (a field request that
// the collector answers once it is up), never by sleeping.
#include <gtest/gtest.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <random>
#include <sstream>
#include <thread>
#include <zmq.hpp>

#include "siloflow/collector/accumulator.hpp"
#include "siloflow/collector/recording.hpp"
#include "siloflow/proto/field_update.hpp"
#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/run_stream.hpp"
#include "siloflow/proto/stream_sink.hpp"
#include "siloflow/proto/zmq_io.hpp"
#include "support/pipeline.hpp"
#include "support/process.hpp"

namespace siloflow {
namespace {

namespace fs = std::filesystem;
using test::collector_ready;
using test::eventually;
using test::expect_contiguous;
using test::Place;
using test::Process;
using test::request_fields;
using test::sim_args;

// Fields recomputed offline from a run's recorded snapshots, in a fresh accumulator.
proto::Fields recompute(const collector::RecordingReader& rec, const std::string& id) {
  collector::BinningSpec b;
  b.transient_time = 0;
  collector::RunAccumulator acc(b, rec.run_info(id));
  for (std::uint64_t i = 0; i < rec.snapshots(id); ++i) {
    const proto::Snapshot s = rec.snapshot(id, i);
    acc.add(s.seq, s.header, proto::arrays_of(s));
  }
  return acc.fields();
}

void expect_same_doubles(const std::vector<double>& a, const std::vector<double>& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!(std::isnan(a[i]) && std::isnan(b[i]))) { ASSERT_EQ(a[i], b[i]) << what << " bin " << i; }
}

void expect_same_fields(const proto::Fields& a, const proto::Fields& b) {
  EXPECT_EQ(a.snapshots_total, b.snapshots_total);
  EXPECT_EQ(a.snapshots_used, b.snapshots_used);
  expect_same_doubles(a.vz_mean, b.vz_mean, "vz_mean");
  expect_same_doubles(a.vz_sem, b.vz_sem, "vz_sem");
  expect_same_doubles(a.density_mean, b.density_mean, "density_mean");
  expect_same_doubles(a.flux_mean, b.flux_mean, "flux_mean");
  EXPECT_EQ(a.count, b.count);
  EXPECT_EQ(a.W, b.W);
  EXPECT_EQ(a.W_err, b.W_err);
}

TEST(Pipeline, TwoSimsInterleavedIntoOneCollectorStaySeparate) {
  Place p("two");
  zmq::context_t ctx;
  const std::string rec_path = p.path("rec.h5");
  Process col(p.collect_args(rec_path), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  // an analyzer following the field updates (subscribed long before the runs end)
  zmq::socket_t sub(ctx, zmq::socket_type::sub);
  sub.set(zmq::sockopt::linger, 0);
  sub.set(zmq::sockopt::subscribe, "");
  sub.connect(p.fields);
  Process a(sim_args(p.listen, "run-A", 300, 3, 100), p.path("a.log"));
  Process b(sim_args(p.listen, "run-B", 400, 5, 150), p.path("b.log"));
  ASSERT_EQ(a.wait(120), 0) << a.output();
  ASSERT_EQ(b.wait(120), 0) << b.output();
  // a late joiner gets every run's fields at once
  const auto late = request_fields(ctx, p.requests, 10);
  ASSERT_TRUE(late.has_value());
  ASSERT_EQ(late->size(), 2u);
  // the follower saw each run's updates, the last one saying the run ended
  std::map<std::string, int> updates;
  std::map<std::string, bool> ended;
  proto::Received r;
  while (proto::receive(sub, r, false, true)) {
    ASSERT_TRUE(r.ok()) << r.decoded.error;
    const auto u = proto::parse_field_update(r.message());
    ++updates[u.fields.run_id];
    ended[u.fields.run_id] = u.run_ended;
  }
  EXPECT_GE(updates["run-A"], 2);
  EXPECT_GE(updates["run-B"], 2);
  EXPECT_TRUE(ended["run-A"] && ended["run-B"]);
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();

  collector::RecordingReader rec(rec_path);
  ASSERT_EQ(rec.run_ids().size(), 2u);
  std::map<std::string, int> grains{{"run-A", 300}, {"run-B", 400}};
  for (const auto& id : rec.run_ids()) {
    SCOPED_TRACE(id);
    ASSERT_TRUE(rec.run_end(id).has_value());
    const auto n = rec.snapshots(id);
    EXPECT_EQ(static_cast<std::int64_t>(n), rec.run_end(id)->snapshots) << "every snapshot sent is recorded";
    EXPECT_GT(n, 5u);
    expect_contiguous(rec, id);
    for (std::uint64_t i = 0; i < n; ++i) ASSERT_EQ(rec.snapshot(id, i).header.count, std::uint64_t(grains[id]));
    // the collector's fields are this run's snapshots alone
    const auto stored = rec.fields(id);
    ASSERT_TRUE(stored.has_value());
    expect_same_fields(*stored, recompute(rec, id));
    for (const auto& u : *late)
      if (u.fields.run_id == id) expect_same_fields(u.fields, *stored);
  }
  EXPECT_DOUBLE_EQ(rec.run_info("run-A").aperture_radius, 3e-3);
  EXPECT_DOUBLE_EQ(rec.run_info("run-B").aperture_radius, 5e-3);
}

TEST(Pipeline, SlowCollectorSlowsTheSimAndLosesNothing) {
  Place p("slow");
  zmq::context_t ctx;
  const std::string rec_path = p.path("rec.h5");
  Process col(p.collect_args(rec_path), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  auto args = sim_args(p.listen, "run-slow", 300, 4, 100, 0.06);
  args.insert(args.end(), {"--set", "stream.window=2"});
  Process sim(args, p.path("sim.log"));
  // freeze the collector for a while once the sim streams: the sim must wait, not drop
  ASSERT_TRUE(eventually(60, [&] {
    const auto f = request_fields(ctx, p.requests, 0.5);
    return f && !f->empty() && f->front().fields.snapshots_total >= 2;
  }));
  col.signal(SIGSTOP);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the slowness itself, not a synchronisation
  col.signal(SIGCONT);
  ASSERT_EQ(sim.wait(120), 0) << sim.output();
  EXPECT_NE(sim.output().find("waited for the collector"), std::string::npos) << sim.output();
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  collector::RecordingReader rec(rec_path);
  const auto n = rec.snapshots("run-slow");
  ASSERT_TRUE(rec.run_end("run-slow").has_value());
  EXPECT_EQ(static_cast<std::int64_t>(n), rec.run_end("run-slow")->snapshots);
  expect_contiguous(rec, "run-slow");
}

TEST(Pipeline, CollectorKilledAndRestartedLosesNoSnapshot) {
  Place p("kill");
  zmq::context_t ctx;
  const std::string rec_path = p.path("rec.h5");
  auto col = std::make_unique<Process>(p.collect_args(rec_path), p.path("collect1.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col->output();
  Process sim(sim_args(p.listen, "run-k", 300, 4, 50, 0.1), p.path("sim.log"));
  // kill it once it has recorded (and acknowledged) a good part of the run
  ASSERT_TRUE(eventually(90, [&] {
    const auto f = request_fields(ctx, p.requests, 0.5);
    return f && !f->empty() && f->front().fields.snapshots_total >= 20;
  }));
  col->signal(SIGKILL);
  ASSERT_EQ(col->wait(10), 128 + SIGKILL);
  std::int64_t before = 0;
  {
    collector::RecordingReader rec(rec_path);  // opens after the kill
    before = static_cast<std::int64_t>(rec.snapshots("run-k"));
    EXPECT_GE(before, 20);
    expect_contiguous(rec, "run-k");
  }
  col = std::make_unique<Process>(p.collect_args(rec_path), p.path("collect2.log"));
  ASSERT_EQ(sim.wait(120), 0) << sim.output();
  col->signal(SIGTERM);
  ASSERT_EQ(col->wait(30), 0) << col->output();
  EXPECT_NE(col->output().find("resumed run run-k"), std::string::npos) << col->output();
  collector::RecordingReader rec(rec_path);
  const auto n = static_cast<std::int64_t>(rec.snapshots("run-k"));
  ASSERT_TRUE(rec.run_end("run-k").has_value());
  EXPECT_EQ(n, rec.run_end("run-k")->snapshots) << "every snapshot sent is recorded exactly once";
  EXPECT_GT(n, before);
  expect_contiguous(rec, "run-k");
  // the restarted collector rebuilt its accumulators from the file and went on
  ASSERT_TRUE(rec.fields("run-k").has_value());
  expect_same_fields(*rec.fields("run-k"), recompute(rec, "run-k"));
}

TEST(Pipeline, SimRestartedFromItsCheckpointContinuesTheRun) {
  Place p("restart");
  zmq::context_t ctx;
  const std::string rec_path = p.path("rec.h5"), cp = p.path("cp.h5");
  Process col(p.collect_args(rec_path), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  auto args = sim_args(p.listen, "run-c", 300, 4, 50, 0.1);
  args.insert(args.end(), {"--set", "io.checkpoint_file=" + cp, "--set", "io.checkpoint_every=2000"});
  {
    Process sim(args, p.path("sim1.log"));
    ASSERT_TRUE(eventually(90, [&] {
      const auto f = request_fields(ctx, p.requests, 0.5);
      return f && !f->empty() && f->front().fields.snapshots_total >= 30 && std::filesystem::exists(cp);
    }));
    sim.signal(SIGKILL);
    sim.wait(10);
  }
  args.insert(args.end(), {"--set", "io.restart_file=" + cp});
  Process again(args, p.path("sim2.log"));
  ASSERT_EQ(again.wait(120), 0) << again.output();
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  collector::RecordingReader rec(rec_path);
  ASSERT_TRUE(rec.run_end("run-c").has_value());
  // the restart sends again, bit for bit, what followed its checkpoint: duplicates dropped, no hole
  EXPECT_EQ(static_cast<std::int64_t>(rec.snapshots("run-c")), rec.run_end("run-c")->snapshots);
  expect_contiguous(rec, "run-c");
  EXPECT_EQ(col.output().find("not in this recording"), std::string::npos) << col.output();
}

TEST(Pipeline, NewCollectorMidRunRecordsOnAndCountsTheGap) {
  Place p("fresh");
  zmq::context_t ctx;
  auto col = std::make_unique<Process>(p.collect_args(p.path("first.h5")), p.path("collect1.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col->output();
  Process sim(sim_args(p.listen, "run-f", 300, 4, 50, 0.1), p.path("sim.log"));
  ASSERT_TRUE(eventually(90, [&] {
    const auto f = request_fields(ctx, p.requests, 0.5);
    return f && !f->empty() && f->front().fields.snapshots_total >= 20;
  }));
  col->signal(SIGKILL);
  col->wait(10);
  // a collector on a new file: it knows nothing of the run; the sim announces it again and goes on
  col = std::make_unique<Process>(p.collect_args(p.path("second.h5")), p.path("collect2.log"));
  ASSERT_EQ(sim.wait(120), 0) << sim.output();
  col->signal(SIGTERM);
  ASSERT_EQ(col->wait(30), 0) << col->output();
  EXPECT_NE(col->output().find("not in this recording"), std::string::npos) << col->output();
  collector::RecordingReader first(p.path("first.h5")), second(p.path("second.h5"));
  ASSERT_TRUE(second.run_end("run-f").has_value());
  const auto n1 = first.snapshots("run-f"), n2 = second.snapshots("run-f");
  EXPECT_GT(n2, 0u);
  // between them the two files hold every snapshot (the sim kept what the first did not acknowledge)
  EXPECT_GE(static_cast<std::int64_t>(n1 + n2), second.run_end("run-f")->snapshots);
  for (std::uint64_t i = 1; i < n2; ++i)
    ASSERT_EQ(second.snapshot("run-f", i).seq, second.snapshot("run-f", i - 1).seq + 1);
}

TEST(Pipeline, InterruptedSimDoesNotWaitForAFrozenCollector) {
  Place p("sigint");
  zmq::context_t ctx;
  Process col(p.collect_args(p.path("rec.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  auto args = sim_args(p.listen, "run-i", 300, 4, 20, 1.0);
  args.insert(args.end(), {"--set", "stream.window=2", "--set", "io.state_file=" + p.path("end.csv")});
  Process sim(args, p.path("sim.log"));
  ASSERT_TRUE(eventually(60, [&] {
    const auto f = request_fields(ctx, p.requests, 0.5);
    return f && !f->empty() && f->front().fields.snapshots_total >= 2;
  }));
  col.signal(SIGSTOP);  // the sim's window fills and it waits
  sim.signal(SIGINT);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(sim.wait(30), 130) << sim.output();
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(took, 15.0) << "stopping waits at most the ack timeout (3 s) for the collector";
  EXPECT_TRUE(std::filesystem::exists(p.path("end.csv"))) << "the final outputs are written";
  EXPECT_NE(sim.output().find("interrupted"), std::string::npos) << sim.output();
  col.signal(SIGCONT);
  col.signal(SIGTERM);
  EXPECT_EQ(col.wait(30), 0) << col.output();
}

TEST(Pipeline, ReplayGivesTheLiveFieldsExactly) {
  Place p("replay");
  zmq::context_t ctx;
  const std::string live = p.path("live.h5"), again = p.path("again.h5");
  {
    Process col(p.collect_args(live), p.path("collect1.log"));
    ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
    Process sim(sim_args(p.listen, "run-r", 300, 4, 50), p.path("sim.log"));
    ASSERT_EQ(sim.wait(120), 0) << sim.output();
    col.signal(SIGTERM);
    ASSERT_EQ(col.wait(30), 0) << col.output();
  }
  Process col(p.collect_args(again), p.path("collect2.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  Process rep({"replay", live, "--to", p.listen}, p.path("replay.log"));
  ASSERT_EQ(rep.wait(60), 0) << rep.output();
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  collector::RecordingReader a(live), b(again);
  ASSERT_EQ(b.snapshots("run-r"), a.snapshots("run-r"));
  ASSERT_TRUE(a.fields("run-r") && b.fields("run-r"));
  expect_same_fields(*a.fields("run-r"), *b.fields("run-r"));
}

TEST(Pipeline, BadMessagesAreCountedAndTheCollectorGoesOn) {
  Place p("bad");
  zmq::context_t ctx;
  Process col(p.collect_args(p.path("rec.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  {
    zmq::socket_t s(ctx, zmq::socket_type::dealer);
    s.set(zmq::sockopt::linger, 2000);
    s.connect(p.listen);
    std::mt19937_64 rng(7);
    for (int i = 0; i < 500; ++i) {
      const std::size_t parts = 1 + rng() % 4;
      for (std::size_t k = 0; k < parts; ++k) {
        std::vector<unsigned char> buf(rng() % 200);
        for (auto& c : buf) c = static_cast<unsigned char>(rng());
        if (k == 0 && buf.size() >= 4 && i % 2) std::memcpy(buf.data(), &proto::kMagic, 4);
        zmq::message_t m(buf.data(), buf.size());
        s.send(m, k + 1 < parts ? zmq::send_flags::sndmore : zmq::send_flags::none);
      }
    }
  }
  // still serving, and a real run still records
  Process sim(sim_args(p.listen, "run-ok", 200, 4, 100, 0.02), p.path("sim.log"));
  ASSERT_EQ(sim.wait(120), 0) << sim.output();
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  EXPECT_NE(col.output().find("500 bad messages"), std::string::npos) << col.output();
  collector::RecordingReader rec(p.path("rec.h5"));
  EXPECT_TRUE(rec.run_end("run-ok").has_value());
}

// Waits (at most 90 s) until the collector's first run has recorded n snapshots.
bool recorded_snapshots(zmq::context_t& ctx, const Place& p, std::int64_t n) {
  return eventually(90, [&] {
    const auto f = request_fields(ctx, p.requests, 0.5);
    return f && !f->empty() && f->front().fields.snapshots_total >= n;
  });
}

// One run id, one run: a second sim announcing a live run id (another token) is refused,
// says so and exits 3; the first sim's run is recorded whole, with its own parameters.
TEST(Pipeline, ASecondSimWithALiveRunIdIsRefusedAndTheRunStaysWhole) {
  Place p("twin");
  zmq::context_t ctx;
  Process col(p.collect_args(p.path("rec.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  Process first(sim_args(p.listen, "run-x", 300, 4, 50, 0.1), p.path("first.log"));
  ASSERT_TRUE(recorded_snapshots(ctx, p, 5));
  Process second(sim_args(p.listen, "run-x", 300, 5, 50, 0.1), p.path("second.log"));
  EXPECT_EQ(second.wait(120), 3) << second.output();
  EXPECT_NE(second.output().find("refused run run-x"), std::string::npos) << second.output();
  ASSERT_EQ(first.wait(120), 0) << first.output();
  col.signal(SIGINT);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  EXPECT_NE(col.output().find("refused run_start of run run-x"), std::string::npos) << col.output();
  collector::RecordingReader rec(p.path("rec.h5"));
  ASSERT_TRUE(rec.run_end("run-x").has_value());
  EXPECT_EQ(static_cast<std::int64_t>(rec.snapshots("run-x")), rec.run_end("run-x")->snapshots);
  expect_contiguous(rec, "run-x");
  EXPECT_DOUBLE_EQ(rec.run_info("run-x").aperture_radius / rec.run_info("run-x").d, 4.0);
  // the token is the sim's secret: neither recorded nor published
  EXPECT_EQ(rec.run_start_json("run-x").find("\"token\""), std::string::npos) << rec.run_start_json("run-x");
}

// A hostile local client that knows a live run's id: its snapshot with a huge sequence
// number, its run_end and its run_start are refused; the genuine run is recorded whole
// (such a snapshot used to truncate it: every later genuine one counted as a duplicate).
// An empty run id is a bad message, and the collector still stops cleanly.
TEST(Pipeline, ForgedMessagesForALiveRunAreRefusedAndTheRunStaysWhole) {
  Place p("forge");
  zmq::context_t ctx;
  Process col(p.collect_args(p.path("rec.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  Process sim(sim_args(p.listen, "run-g", 300, 4, 50, 0.1), p.path("sim.log"));
  ASSERT_TRUE(recorded_snapshots(ctx, p, 5));
  zmq::socket_t forger(ctx, zmq::socket_type::dealer);
  forger.set(zmq::sockopt::linger, 0);
  forger.connect(p.listen);
  const std::vector<std::int64_t> id{1};
  const std::vector<double> v{0.0};
  proto::SnapshotHeader h;
  h.count = 1;
  std::string body;
  proto::MessageView snap = proto::snapshot_message("run-g", h, {id, v, v, v, v, v, v, {}}, body);
  snap.seq = 1000000000;
  ASSERT_TRUE(proto::send(forger, snap));
  snap.seq = 1000000001;
  ASSERT_TRUE(proto::send(forger, snap));
  proto::RunEnd e;
  e.reason = "finished";
  const std::string end_body = proto::run_end_json(e);
  proto::MessageView end = proto::body_message(proto::Kind::run_end, "run-g", end_body);
  end.seq = 1000000002;
  ASSERT_TRUE(proto::send(forger, end));
  proto::RunInfo info = collector::RecordingReader(p.path("rec.h5")).run_info("run-g");
  info.token = proto::make_run_token();  // a guess
  const std::string start_body = proto::run_info_json(info);
  ASSERT_TRUE(proto::send(forger, proto::body_message(proto::Kind::run_start, "run-g", start_body)));
  {  // an empty run id (the encoder itself refuses unprintable or longer ones)
    const std::string hb = proto::heartbeat_body({});
    ASSERT_TRUE(proto::send(forger, proto::body_message(proto::Kind::heartbeat, "", hb)));
  }
  // the forger hears "announce it first" for its snapshots and run_end, then "refused"
  std::vector<std::uint32_t> statuses;
  ASSERT_TRUE(eventually(20, [&] {
    proto::Received r;
    while (proto::receive(forger, r, false, true))
      if (r.ok() && r.message().kind == proto::Kind::ack)
        statuses.push_back(proto::parse_ack_body(r.message().body).status);
    return std::find(statuses.begin(), statuses.end(), proto::kAckRefused) != statuses.end();
  }));
  EXPECT_NE(std::find(statuses.begin(), statuses.end(), proto::kAckUnknownRun), statuses.end());
  ASSERT_EQ(sim.wait(120), 0) << sim.output();
  col.signal(SIGINT);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  EXPECT_NE(col.output().find("1 bad messages"), std::string::npos) << col.output();
  collector::RecordingReader rec(p.path("rec.h5"));
  ASSERT_TRUE(rec.run_end("run-g").has_value());
  EXPECT_EQ(static_cast<std::int64_t>(rec.snapshots("run-g")), rec.run_end("run-g")->snapshots);
  EXPECT_GT(rec.run_end("run-g")->snapshots, 5);
  expect_contiguous(rec, "run-g");
  for (std::uint64_t i = 0; i < rec.snapshots("run-g"); ++i) ASSERT_LT(rec.snapshot("run-g", i).seq, 1000000000u);
}

void write_dump(const std::string& path, bool malformed);  // below

// The run_start of a one-grain test run `id` holding `token`.
proto::RunInfo one_grain_run(const std::string& id, const std::string& token) {
  proto::RunInfo info;
  info.run_id = id;
  info.d = 1e-3;
  info.aperture_radius = 3e-3;
  info.silo_radius = 1e-2;
  info.snapshot_interval = 0.01;
  info.particles = 1;
  info.token = token;
  return info;
}

// Streams snapshots `from`..`to` of run `id` as a source holding `token` (announcing the
// run first); returns why the collector stopped taking them ("" if it took them all).
std::string stream_as(zmq::context_t& ctx, const Place& p, const std::string& id, const std::string& token,
                      std::uint64_t from, std::uint64_t to, bool end) {
  proto::StreamOptions o;
  o.endpoint = p.listen;
  o.connect_timeout = 10;
  proto::StreamSink sink(ctx, o, *spdlog::default_logger());
  proto::RunStream rs(sink, id, from);
  rs.start(one_grain_run(id, token));
  const std::vector<std::int64_t> ids{1};
  const std::vector<double> v{0.0};
  for (std::uint64_t k = from; k <= to; ++k) {
    proto::SnapshotHeader h;
    h.count = 1;
    h.step = static_cast<std::int64_t>(k);
    h.time = 0.01 * static_cast<double>(k);
    rs.snapshot(h, {ids, v, v, v, v, v, v, {}});
  }
  if (end) {
    proto::RunEnd e;
    e.reason = "completed";
    e.snapshots = static_cast<std::int64_t>(to);
    rs.end(e);
  }
  sink.flush();
  return sink.active() ? "" : sink.gave_up_because();
}

// After a collector restart the run's owner is still known: the recorded run_start keeps
// the digest of the run's token (never the token), so a client announcing the resumed run
// with another token is refused (it used to be trusted as the first announcer), and the
// genuine source, with its token, continues the run without a hole.
TEST(Pipeline, AfterACollectorRestartOnlyTheRunsOwnSourceContinuesIt) {
  Place p("owner");
  zmq::context_t ctx;
  const std::string rec_path = p.path("rec.h5");
  const std::string token = proto::make_run_token();
  auto col = std::make_unique<Process>(p.collect_args(rec_path), p.path("collect1.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col->output();
  ASSERT_EQ(stream_as(ctx, p, "run-o", token, 1, 3, false), "");
  col->signal(SIGKILL);
  ASSERT_EQ(col->wait(10), 128 + SIGKILL);
  col = std::make_unique<Process>(p.collect_args(rec_path), p.path("collect2.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col->output();
  const std::string forged = stream_as(ctx, p, "run-o", proto::make_run_token(), 4, 9, true);
  EXPECT_NE(forged.find("refused run run-o"), std::string::npos) << forged;
  EXPECT_EQ(stream_as(ctx, p, "run-o", token, 4, 5, true), "");
  col->signal(SIGINT);
  ASSERT_EQ(col->wait(30), 0) << col->output();
  EXPECT_NE(col->output().find("its token's digest differs"), std::string::npos) << col->output();
  collector::RecordingReader rec(rec_path);
  ASSERT_EQ(rec.snapshots("run-o"), 5u);
  expect_contiguous(rec, "run-o");
  ASSERT_TRUE(rec.run_end("run-o").has_value());
  EXPECT_EQ(rec.run_end("run-o")->snapshots, 5);
  const std::string start = rec.run_start_json("run-o");
  EXPECT_NE(start.find(proto::token_digest(token)), std::string::npos) << start;
  EXPECT_EQ(start.find(token), std::string::npos) << "the token itself is never recorded";
  EXPECT_EQ(start.find("\"token\""), std::string::npos) << start;
}

// A run's time does not go back: a snapshot of the run (from its own source, with its
// token) earlier than the last recorded one is a bad message, not recorded.
TEST(Pipeline, ASnapshotEarlierThanTheRunsLastIsNotRecorded) {
  Place p("backwards");
  zmq::context_t ctx;
  const std::string rec_path = p.path("rec.h5"), token = proto::make_run_token();
  Process col(p.collect_args(rec_path), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  ASSERT_EQ(stream_as(ctx, p, "run-b", token, 1, 3, false), "");  // t = 0.01, 0.02, 0.03 s
  {
    proto::StreamOptions o;
    o.endpoint = p.listen;
    o.connect_timeout = 10;
    o.wait_limit = 3;  // the bad snapshot is never acknowledged
    proto::StreamSink sink(ctx, o, *spdlog::default_logger());
    proto::RunStream rs(sink, "run-b", 4);
    rs.start(one_grain_run("run-b", token));
    const std::vector<std::int64_t> ids{1};
    const std::vector<double> v{0.0};
    proto::SnapshotHeader h;
    h.count = 1;
    h.step = 4;
    h.time = 0.005;  // before t = 0.03 s
    rs.snapshot(h, {ids, v, v, v, v, v, v, {}});
    sink.flush();
  }
  col.signal(SIGINT);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  EXPECT_NE(col.output().find("before the run's last recorded snapshot"), std::string::npos) << col.output();
  collector::RecordingReader rec(rec_path);
  EXPECT_EQ(rec.snapshots("run-b"), 3u);
}

// After its run_end a run takes no snapshot unless announced again (a sim continuing it sends
// run_start first): one from the run's own source and connection is a bad message, not recorded
// (it was: the file held a snapshot after the run's end).
TEST(Pipeline, ASnapshotAfterItsRunsEndIsNotRecorded) {
  Place p("afterend");
  zmq::context_t ctx;
  const std::string rec_path = p.path("rec.h5");
  Process col(p.collect_args(rec_path), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  {
    proto::StreamOptions o;
    o.endpoint = p.listen;
    o.connect_timeout = 10;
    o.wait_limit = 3;  // the late snapshot is never acknowledged
    proto::StreamSink sink(ctx, o, *spdlog::default_logger());
    proto::RunStream rs(sink, "run-e", 1);
    rs.start(one_grain_run("run-e", proto::make_run_token()));
    const std::vector<std::int64_t> ids{1};
    const std::vector<double> v{0.0};
    proto::SnapshotHeader h;
    h.count = 1;
    for (int k = 1; k <= 3; ++k) {
      h.step = k;
      h.time = 0.01 * k;
      rs.snapshot(h, {ids, v, v, v, v, v, v, {}});
    }
    proto::RunEnd e;
    e.snapshots = 3;
    rs.end(e);
    h.step = 4;
    h.time = 0.04;
    rs.snapshot(h, {ids, v, v, v, v, v, v, {}});
    sink.flush();
  }
  col.signal(SIGINT);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  EXPECT_NE(col.output().find("snapshot 5 of run run-e: after the run's run_end"), std::string::npos) << col.output();
  collector::RecordingReader rec(rec_path);
  EXPECT_EQ(rec.snapshots("run-e"), 3u);
  ASSERT_TRUE(rec.run_end("run-e"));
  EXPECT_EQ(rec.run_end("run-e")->reason, "completed");
}

// import-dump --token-file: the import keeps its run's token in the file (made 0600), so
// the same import continues (here: re-sends, as duplicates) its run in a recording a
// restarted collector resumed; an import without it is refused, saying what to give;
// a token file open to other users is refused.
TEST(Pipeline, AnImportContinuesItsRunAfterARestartOnlyWithItsTokenFile) {
  Place p("tokenfile");
  zmq::context_t ctx;
  const std::string dump = p.path("dump.txt"), tf = p.path("run.token"), rec_path = p.path("rec.h5");
  write_dump(dump, false);
  const std::vector<std::string> import{"import-dump", dump,   "--dim", "3",        "--R", "3e-3", "--H",
                                        "0.02",        "--dt", "1e-5",  "--run-id", "imp", "--to", p.listen};
  auto with_token = import;
  with_token.insert(with_token.end(), {"--token-file", tf});
  auto col = std::make_unique<Process>(p.collect_args(rec_path), p.path("collect1.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col->output();
  Process first(with_token, p.path("first.log"));
  ASSERT_EQ(first.wait(60), 0) << first.output();
  ASSERT_TRUE(fs::exists(tf));
  EXPECT_EQ(fs::status(tf).permissions() & fs::perms::all, fs::perms::owner_read | fs::perms::owner_write);
  col->signal(SIGTERM);
  ASSERT_EQ(col->wait(30), 0) << col->output();
  col = std::make_unique<Process>(p.collect_args(rec_path), p.path("collect2.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col->output();
  Process other(import, p.path("other.log"));
  EXPECT_EQ(other.wait(60), 1) << other.output();
  EXPECT_NE(other.output().find("refused run imp"), std::string::npos) << other.output();
  EXPECT_NE(other.output().find("--token-file"), std::string::npos) << other.output();
  Process again(with_token, p.path("again.log"));
  EXPECT_EQ(again.wait(60), 0) << again.output();
  fs::permissions(tf, fs::perms::group_read | fs::perms::others_read, fs::perm_options::add);
  Process open_file(with_token, p.path("open.log"));
  EXPECT_EQ(open_file.wait(60), 1) << open_file.output();
  EXPECT_NE(open_file.output().find("readable by other users (chmod 600"), std::string::npos) << open_file.output();
  col->signal(SIGTERM);
  ASSERT_EQ(col->wait(30), 0) << col->output();
  collector::RecordingReader rec(rec_path);
  EXPECT_EQ(rec.snapshots("imp"), 2u) << "the re-import's frames are duplicates";
  expect_contiguous(rec, "imp");
}

// Controls: a stop reaches the sim only with the collector's control key (in
// RECORDING.control-key, 0600); without it, or with a wrong one, the collector refuses it
// and the run goes on (any local client could stop a run before).
TEST(Pipeline, AStopWithoutTheControlKeyIsRefused) {
  Place p("control");
  zmq::context_t ctx;
  Process col(p.collect_args(p.path("rec.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  const std::string key_file = p.path("rec.h5.control-key");
  ASSERT_TRUE(fs::exists(key_file));
  EXPECT_EQ(fs::status(key_file).permissions() & fs::perms::all, fs::perms::owner_read | fs::perms::owner_write);
  std::string key;
  std::ifstream(key_file) >> key;
  ASSERT_EQ(key.size(), 32u);
  Process sim(sim_args(p.listen, "run-k", 300, 4, 50, 20.0), p.path("sim.log"));
  ASSERT_TRUE(recorded_snapshots(ctx, p, 3));
  zmq::socket_t req(ctx, zmq::socket_type::dealer);
  req.set(zmq::sockopt::linger, 1000);
  req.connect(p.requests);
  for (const std::string& body : {std::string(R"({"command": "stop"})"),
                                  std::string(R"({"command": "stop", "key": "0123"})"), std::string("not json")})
    ASSERT_TRUE(proto::send(req, proto::body_message(proto::Kind::control, "run-k", body)));
  ASSERT_TRUE(eventually(20, [&] { return col.output().find("refused (3 so far)") != std::string::npos; }))
      << col.output();
  EXPECT_TRUE(sim.running()) << "a refused stop does not stop the run";
  const std::string keyed = R"({"command": "stop", "reason": "test", "key": ")" + key + R"("})";
  ASSERT_TRUE(proto::send(req, proto::body_message(proto::Kind::control, "run-k", keyed)));
  ASSERT_EQ(sim.wait(120), 0) << sim.output();
  col.signal(SIGINT);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  EXPECT_EQ(col.output().find(key), std::string::npos) << "the key is not logged (nor passed on)";
  collector::RecordingReader rec(p.path("rec.h5"));
  ASSERT_TRUE(rec.run_end("run-k").has_value());
  EXPECT_EQ(rec.run_end("run-k")->reason, "stopped");
  EXPECT_LT(rec.run_end("run-k")->discharge_time, 10.0);
}

// A LAMMPS dump with three frames: a grain falling through the aperture, one
// re-inserted at the top, one that left, the rest at rest.
void write_dump(const std::string& path, bool malformed) {
  std::ofstream o(path);
  const double zs[3][4] = {{0.002, 0.0005, 0.001, 0.01}, {0.0005, -0.0005, 0.03, 0.01}, {-0.001, -0.002, 0.029, 0.01}};
  for (int f = 0; f < 3; ++f) {
    const int n = f == 0 ? 4 : 3;  // grain 4 vanishes after frame 0
    o << "ITEM: TIMESTEP\n"
      << 1000 * (f + 1) << "\nITEM: NUMBER OF ATOMS\n"
      << n << "\nITEM: BOX BOUNDS ff ff ff\n-0.1 0.1\n-0.1 0.1\n-0.1 0.1\nITEM: ATOMS id type vz z x y vx vy\n";
    for (int i = 0; i < n; ++i) {
      const double z = zs[f][i] + 0.05;  // the dump's aperture plane is at z = 0.05
      o << (i + 1) << " 1 " << -0.1 * (i + 1) << " ";
      if (malformed && f == 1 && i == 1)
        o << "oops";  // line 24
      else
        o << z;
      o << " " << 0.001 * i << " 0 0 0\n";
    }
  }
}

// A dump whose 4th frame has no atoms: refused naming the file and line; the frames before
// it are recorded and the run ends as failed (it used to be left as a half run).
TEST(Pipeline, AFailedImportEndsItsRunAsFailed) {
  Place p("dumpfail");
  zmq::context_t ctx;
  const std::string dump = p.path("zero.txt");
  {
    std::ofstream o(dump);
    for (int f = 0; f < 4; ++f) {
      const int n = f == 3 ? 0 : 2;
      o << "ITEM: TIMESTEP\n"
        << 1000 * (f + 1) << "\nITEM: NUMBER OF ATOMS\n"
        << n << "\nITEM: BOX BOUNDS ff ff ff\n-0.1 0.1\n-0.1 0.1\n-0.1 0.1\nITEM: ATOMS id x y z vx vy vz\n";
      for (int i = 0; i < n; ++i) o << i + 1 << " " << 0.001 * i << " 0 " << 0.01 - 0.001 * f << " 0 0 -0.1\n";
    }
  }
  Process col(p.collect_args(p.path("rec.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  Process imp({"import-dump", dump, "--dim", "3", "--R", "3e-3", "--H", "0.02", "--run-id", "zero", "--to", p.listen},
              p.path("import.log"));
  EXPECT_EQ(imp.wait(60), 1) << imp.output();
  // frame 4 starts at line 34 (9 + 2 lines a frame); its atom count is on line 37
  EXPECT_NE(imp.output().find("zero.txt:37: a frame of 0 atoms (timestep 4000)"), std::string::npos) << imp.output();
  EXPECT_NE(imp.output().find("run zero ends as failed"), std::string::npos) << imp.output();
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  collector::RecordingReader rec(p.path("rec.h5"));
  ASSERT_TRUE(rec.run_end("zero").has_value());
  EXPECT_EQ(rec.run_end("zero")->reason, "failed");
  EXPECT_EQ(rec.snapshots("zero"), 2u);  // frames 2 and 3 (the first is the crossings' reference)
}

TEST(Pipeline, ImportDumpStreamsLikeASim) {
  Place p("dump");
  zmq::context_t ctx;
  const std::string dump = p.path("dump.txt");
  // grain 1: above, above, below -> crosses once (frame 2); grain 2: above -> below (frame 1);
  // grain 3: jumps up 29 mm (re-inserted, frame 1); grain 4 vanishes after frame 0 (frame 1)
  write_dump(dump, false);
  Process col(p.collect_args(p.path("rec.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  Process imp({"import-dump", dump,   "--dim",    "3", "--d", "1e-3", "--R",      "3e-3",   "--H",  "0.02",
               "--dt",        "1e-5", "--center", "0", "0",   "0.05", "--run-id", "lammps", "--to", p.listen},
              p.path("import.log"));
  ASSERT_EQ(imp.wait(60), 0) << imp.output();
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  collector::RecordingReader rec(p.path("rec.h5"));
  // the first frame is the reference for the crossings; the two after it are streamed
  ASSERT_EQ(rec.snapshots("lammps"), 2u);
  EXPECT_EQ(rec.run_info("lammps").source, "import-dump");
  EXPECT_DOUBLE_EQ(rec.run_info("lammps").snapshot_interval, 1000 * 1e-5);
  const auto s1 = rec.snapshot("lammps", 0), s2 = rec.snapshot("lammps", 1);
  EXPECT_NEAR(s1.z[0], 0.0005, 1e-12);  // shifted to the aperture plane
  EXPECT_NEAR(s1.vz[1], -0.2, 1e-12);
  EXPECT_EQ(s1.header.crossed, 3);  // grain 2 through, grain 3 re-inserted, grain 4 gone
  EXPECT_EQ(s2.header.crossed, 1);  // grain 1 through
  EXPECT_NEAR(s2.header.time, 3000 * 1e-5, 1e-15);

  write_dump(dump, true);
  Process bad(
      {"import-dump", dump, "--dim", "3", "--R", "3e-3", "--H", "0.02", "--to", p.listen, "--connect-timeout", "0.5"},
      p.path("bad.log"));
  EXPECT_EQ(bad.wait(60), 1);
  EXPECT_NE(bad.output().find("dump.txt:24: z 'oops' is not a finite number"), std::string::npos) << bad.output();
}

// A dump followed while it is written: frames go into a named pipe one at a time, as a
// LIGGGHTS run under mpirun writes them; `import-dump --follow` streams each once whole
// (one cut inside an atom line), and the run ends "completed" when the writer closes the
// pipe. With no collector at --to, the import fails at once saying so.
TEST(Pipeline, ImportDumpFollowsAPipeLiveAndFailsWithNoCollector) {
  Place p("follow");
  zmq::context_t ctx;
  const std::string pipe = p.path("dump.pipe");
  ASSERT_EQ(::mkfifo(pipe.c_str(), 0600), 0);
  Process col(p.collect_args(p.path("rec.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  Process imp({"import-dump", "--follow", pipe, "--idle-timeout", "20", "--dim", "3", "--R", "3e-3", "--H", "0.02",
               "--dt", "1e-5", "--run-id", "live", "--to", p.listen},
              p.path("import.log"));
  const auto frame = [](int k) {
    std::ostringstream o;
    o << "ITEM: TIMESTEP\n"
      << 1000 * k << "\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS ff ff ff\n-0.1 0.1\n-0.1 0.1\n-0.1 0.1\n"
      << "ITEM: ATOMS id x y z vx vy vz radius\n";
    for (int i = 0; i < 3; ++i) o << i + 1 << " " << 0.001 * i << " 0 " << 0.01 - 0.001 * k << " 0 0 -0.1 5e-4\n";
    return o.str();
  };
  {
    std::ofstream w(pipe);  // blocks until the importer has the pipe open
    for (int k = 1; k <= 6; ++k) {
      const std::string f = frame(k);
      const std::size_t cut = f.size() - 10;
      w << f.substr(0, cut) << std::flush;
      std::this_thread::sleep_for(std::chrono::milliseconds(40));
      w << f.substr(cut) << std::flush;
    }
    // after the 2nd frame the run is live in the collector, before the writer is done
    EXPECT_TRUE(eventually(20, [&] {
      collector::RecordingReader r(p.path("rec.h5"));
      return r.has_run("live") && r.snapshots("live") >= 1;
    }));
  }  // the writer closes the pipe: the import ends
  ASSERT_EQ(imp.wait(60), 0) << imp.output();
  EXPECT_NE(imp.output().find("dump.pipe (pipe, followed)"), std::string::npos) << imp.output();
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  {
    collector::RecordingReader rec(p.path("rec.h5"));
    ASSERT_EQ(rec.snapshots("live"), 5u);  // frames 2-6 (the first is the crossings' reference)
    ASSERT_TRUE(rec.run_end("live").has_value());
    EXPECT_EQ(rec.run_end("live")->reason, "completed");
    const auto last = rec.snapshot("live", 4);
    EXPECT_EQ(last.header.step, 6000);
    ASSERT_EQ(last.radius.size(), 3u);
    EXPECT_DOUBLE_EQ(last.radius[2], 5e-4);
  }
  // no collector: exit 1 with what to do, not "no collector took them" and 0
  const std::string dump = p.path("d.txt");
  std::ofstream(dump) << frame(1) << frame(2);
  Process lonely({"import-dump", dump, "--dim", "3", "--R", "3e-3", "--H", "0.02", "--to", "ipc://" + p.path("nobody"),
                  "--connect-timeout", "0.5"},
                 p.path("lonely.log"));
  EXPECT_EQ(lonely.wait(30), 1) << lonely.output();
  EXPECT_NE(lonely.output().find("no collector answered at ipc://"), std::string::npos) << lonely.output();
}

// `attach` runs an external code (here a script writing a dump frame every 50 ms until
// asked to stop, then one last frame), follows its dump into the collector, and on a
// keyed stop (what `analyze --stop-converged` sends) stops it: by SIGINT to its process
// group, or (--stop-file) by creating the file the code checks, the script then ignoring
// SIGINT. Either way the code's last frame is recorded and the run ends "stopped".
void attach_and_stop(bool by_file) {
  Place p(by_file ? "attach_file" : "attach");
  zmq::context_t ctx;
  const std::string script = p.path("engine.sh"), dump = p.path("dump.silo"), stop = p.path("STOP");
  std::ofstream(script)
      << "frame() { printf 'ITEM: TIMESTEP\\n%d\\nITEM: NUMBER OF ATOMS\\n2\\nITEM: BOX BOUNDS ff ff ff\\n"
         "-1 1\\n-1 1\\n-1 1\\nITEM: ATOMS id x y z vx vy vz\\n1 0.001 0 0.01 0 0 -0.1\\n"
         "2 0.002 0 0.02 0 0 -0.1\\n' $1 >> \"$DUMP\"; }\n"
      << (by_file ? "trap '' INT\n" : "trap 'frame 999999; exit 0' INT\n")
      << "k=1; while true; do frame $((k * 100)); k=$((k + 1)); sleep 0.05; "
      << (by_file ? "if [ -f \"$STOP\" ]; then frame 999999; exit 0; fi; " : "") << "done\n";
  Process col(p.collect_args(p.path("rec.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  std::vector<std::string> args{"attach",
                                "--dump",
                                dump,
                                "--dim",
                                "3",
                                "--R",
                                "3e-3",
                                "--H",
                                "0.02",
                                "--dt",
                                "1e-5",
                                "--run-id",
                                "ext",
                                "--to",
                                p.listen,
                                "--log",
                                p.path("engine.log")};
  if (by_file) args.insert(args.end(), {"--stop-file", stop, "--stop-grace", "20"});
  args.insert(args.end(), {"--", "env", "DUMP=" + dump, "STOP=" + stop, "bash", script});
  Process att(args, p.path("attach.log"));
  ASSERT_TRUE(eventually(30, [&] {
    if (!fs::exists(p.path("rec.h5"))) return false;
    collector::RecordingReader r(p.path("rec.h5"));
    return r.has_run("ext") && r.snapshots("ext") >= 3;
  })) << att.output();
  EXPECT_TRUE(att.running()) << att.output();
  std::string key;
  std::ifstream(p.path("rec.h5.control-key")) >> key;
  zmq::socket_t req(ctx, zmq::socket_type::dealer);
  req.set(zmq::sockopt::linger, 1000);
  req.connect(p.requests);
  ASSERT_TRUE(
      proto::send(req, proto::body_message(proto::Kind::control, "ext",
                                           R"({"command": "stop", "reason": "test", "key": ")" + key + R"("})")));
  ASSERT_EQ(att.wait(60), 0) << att.output();
  if (by_file) {
    EXPECT_NE(att.output().find("creating the stop file " + stop), std::string::npos) << att.output();
    EXPECT_EQ(att.output().find("SIGINT"), std::string::npos) << att.output();
  } else {
    EXPECT_NE(att.output().find("SIGINT to env's process group"), std::string::npos) << att.output();
  }
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  collector::RecordingReader rec(p.path("rec.h5"));
  ASSERT_TRUE(rec.run_end("ext").has_value());
  EXPECT_EQ(rec.run_end("ext")->reason, "stopped");
  const std::uint64_t n = rec.snapshots("ext");
  ASSERT_GE(n, 3u);
  EXPECT_EQ(rec.snapshot("ext", n - 1).header.step, 999999) << "the code's last frame, written after the stop";
}

TEST(Pipeline, AttachRunsAnExternalCodeAndStopsItOnAControl) { attach_and_stop(false); }
TEST(Pipeline, AttachStopsACodeThroughItsStopFile) { attach_and_stop(true); }

TEST(Pipeline, RemoteBindNeedsCurveKeys) {
  Place p("curve");
  Process open_bind({"collect", "--listen", "tcp://0.0.0.0:0", "--no-record"}, p.path("c1.log"));
  EXPECT_EQ(open_bind.wait(20), 1);
  EXPECT_NE(open_bind.output().find("needs CURVE keys"), std::string::npos) << open_bind.output();
  Process keygen({"keygen", "--out", p.path("k")}, p.path("k.log"));
  ASSERT_EQ(keygen.wait(20), 0) << keygen.output();
  EXPECT_TRUE(fs::exists(p.path("k.key")) && fs::exists(p.path("k.pub")));
  EXPECT_EQ(fs::status(p.path("k.key")).permissions() & fs::perms::others_read, fs::perms::none);

  // with the key the collector binds every interface, and a sim holding its public key streams to it
  zmq::context_t ctx;
  Process col({"collect", "--listen", "tcp://0.0.0.0:*", "--fields", p.fields, "--requests", p.requests, "--record",
               p.path("rec.h5"), "--curve-key", p.path("k.key"), "--set", "collect.status_seconds=0"},
              p.path("c2.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  // the port the collector was given by the system
  const std::string out = col.output(), tag = "snapshots on tcp://0.0.0.0:";
  const auto at = out.find(tag);
  ASSERT_NE(at, std::string::npos) << out;
  const std::string port = out.substr(at + tag.size(), out.find(',', at) - at - tag.size());
  const std::string remote = "tcp://127.0.0.1:" + port;
  auto args = sim_args(remote, "run-curve", 200, 4, 100, 0.02);
  args.insert(args.end(), {"--set", "stream.server_key=" + p.path("k.pub")});
  Process sim(args, p.path("sim.log"));
  ASSERT_EQ(sim.wait(120), 0) << sim.output();
  // without the key the handshake fails: the sim stops (stream.required) with status 3
  auto plain = sim_args(remote, "run-plain", 200, 4, 100, 0.01);
  plain.insert(plain.end(), {"--set", "stream.connect_timeout=1"});
  Process sim2(plain, p.path("sim2.log"));
  ASSERT_EQ(sim2.wait(120), 3) << sim2.output();
  EXPECT_NE(sim2.output().find("streaming stops"), std::string::npos) << sim2.output();
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  {
    collector::RecordingReader rec(p.path("rec.h5"));
    EXPECT_TRUE(rec.run_end("run-curve").has_value());
    EXPECT_FALSE(rec.has_run("run-plain"));
  }

  // an allow-list: only a sim whose key is listed gets in
  fs::create_directories(p.path("clients"));
  Process k1({"keygen", "--out", p.path("sim1")}, p.path("k1.log"));
  Process k2({"keygen", "--out", p.path("stranger")}, p.path("k2.log"));
  ASSERT_EQ(k1.wait(20), 0);
  ASSERT_EQ(k2.wait(20), 0);
  fs::copy_file(p.path("sim1.pub"), p.path("clients/sim1.pub"));  // the collector holds public keys only
  Process col2({"collect", "--listen", "tcp://0.0.0.0:*", "--fields", p.fields, "--requests", p.requests, "--record",
                p.path("rec2.h5"), "--curve-key", p.path("k.key"), "--curve-clients", p.path("clients"), "--set",
                "collect.status_seconds=0"},
               p.path("c3.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col2.output();
  const std::string out2 = col2.output();
  const auto at2 = out2.find(tag);
  ASSERT_NE(at2, std::string::npos) << out2;
  const std::string remote2 =
      "tcp://127.0.0.1:" + out2.substr(at2 + tag.size(), out2.find(',', at2) - at2 - tag.size());
  auto listed = sim_args(remote2, "run-listed", 200, 4, 100, 0.01);
  listed.insert(listed.end(),
                {"--set", "stream.server_key=" + p.path("k.pub"), "--set", "stream.client_key=" + p.path("sim1.key")});
  Process s0(listed, p.path("s0.log"));
  ASSERT_EQ(s0.wait(120), 0) << s0.output();
  auto stranger = sim_args(remote2, "run-stranger", 200, 4, 100, 0.01);
  stranger.insert(stranger.end(), {"--set", "stream.server_key=" + p.path("k.pub"), "--set",
                                   "stream.client_key=" + p.path("stranger.key"), "--set", "stream.connect_timeout=1"});
  Process s1(stranger, p.path("s1.log"));
  ASSERT_EQ(s1.wait(120), 3) << s1.output();
  EXPECT_NE(s1.output().find("streaming stops"), std::string::npos) << s1.output();
  col2.signal(SIGTERM);
  ASSERT_EQ(col2.wait(30), 0) << col2.output();
  EXPECT_NE(col2.output().find("refused"), std::string::npos) << col2.output();
  collector::RecordingReader rec2(p.path("rec2.h5"));
  EXPECT_FALSE(rec2.has_run("run-stranger"));
  EXPECT_TRUE(rec2.run_end("run-listed").has_value());
}

// A client on a raw DEALER socket that speaks the ingest protocol itself: for messages the
// real sources never send (forged, unphysical), and to know exactly what was acknowledged.
class RawSource {
 public:
  RawSource(zmq::context_t& ctx, const std::string& endpoint) : s_(ctx, zmq::socket_type::dealer) {
    s_.set(zmq::sockopt::linger, 0);
    s_.connect(endpoint);
  }
  void send(proto::MessageView m) { ASSERT_TRUE(proto::send(s_, m)); }
  void run_start(const proto::RunInfo& info) {
    const std::string body = proto::run_info_json(info);
    send(proto::body_message(proto::Kind::run_start, info.run_id, body));
  }
  // Acks received within `seconds` (until `until` holds for one of them).
  std::vector<proto::Ack> acks(double seconds, const std::function<bool(const proto::Ack&)>& until = {}) {
    std::vector<proto::Ack> out;
    for (const auto& [id, a] :
         acks_by_run(seconds, [&](const std::string&, const proto::Ack& a) { return until && until(a); }))
      out.push_back(a);
    return out;
  }
  using RunAck = std::pair<std::string, proto::Ack>;
  std::vector<RunAck> acks_by_run(double seconds,
                                  const std::function<bool(const std::string&, const proto::Ack&)>& until) {
    std::vector<RunAck> out;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
      zmq::pollitem_t it{s_.handle(), 0, ZMQ_POLLIN, 0};
      if (zmq::poll(&it, 1, std::chrono::milliseconds(20)) <= 0) continue;
      proto::Received r;
      while (proto::receive(s_, r, false, true))
        if (r.ok() && r.message().kind == proto::Kind::ack) {
          out.emplace_back(r.message().run_id, proto::parse_ack_body(r.message().body));
          if (until(out.back().first, out.back().second)) return out;
        }
    }
    return out;
  }

 private:
  zmq::socket_t s_;
};

proto::RunInfo raw_info(const std::string& id) {
  proto::RunInfo info = one_grain_run(id, proto::make_run_token());
  info.particles = 1000;
  return info;
}

// Snapshot `seq` of n grains with values that do not compress (a full disk comes soon).
struct RawSnapshot {
  std::vector<std::int64_t> id;
  std::vector<double> x, y, z, vx, vy, vz;
  proto::SnapshotHeader h;
  std::string body;
  RawSnapshot(std::uint64_t seq, std::size_t n) : id(n), x(n), y(n), z(n), vx(n), vy(n), vz(n) {
    std::mt19937_64 rng(seq);
    std::uniform_real_distribution<double> u(-0.01, 0.01);
    for (std::size_t i = 0; i < n; ++i) {
      id[i] = static_cast<std::int64_t>(i + 1);
      x[i] = u(rng), y[i] = u(rng), z[i] = u(rng), vx[i] = u(rng), vy[i] = u(rng), vz[i] = u(rng);
    }
    h.count = n;
    h.step = static_cast<std::int64_t>(seq);
    h.time = 0.01 * static_cast<double>(seq);
  }
  proto::MessageView message(const std::string& run_id, std::uint64_t seq) {
    proto::MessageView m = proto::snapshot_message(run_id, h, {id, x, y, z, vx, vy, vz, {}}, body);
    m.seq = seq;
    return m;
  }
};

// The collector's recording on a full disk (its file size limited with RLIMIT_FSIZE, as
// `ulimit -f` does: writes past it fail with EFBIG, and the collector ignores the SIGXFSZ
// that would otherwise kill it): one error line naming the failed write, a clean exit with
// status 1 (it used to crash with SIGSEGV inside HDF5 after the failed flush), and a
// readable recording holding every snapshot it acknowledged.
TEST(Pipeline, ACollectorOnAFullDiskExitsCleanlyKeepingWhatItAcknowledged) {
  Place p("fulldisk");
  zmq::context_t ctx;
  const std::string recording = p.path("rec.h5");
  std::string command = "ulimit -f 1000; exec " SILOFLOW_BINARY;  // 1000 blocks of 1 kB
  for (const auto& a : p.collect_args(recording)) command += " '" + a + "'";
  std::ofstream(p.path("collect.log"), std::ios::trunc);
  study::ChildProcess col({"-c", command}, p.path("collect.log"), "/bin/bash");
  const auto output = [&] {
    std::ifstream in(p.path("collect.log"));
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << output();
  RawSource src(ctx, p.listen);
  src.run_start(raw_info("full"));
  ASSERT_FALSE(src.acks(10, [](const proto::Ack& a) { return a.status == proto::kAckOk; }).empty()) << output();
  // 4 snapshots in flight, as a sim's window; 56 kB each: the limit comes after ~15
  std::uint64_t acked = 0, sent = 0;
  while (col.running() && sent < 200) {
    while (sent < acked + 4) {
      RawSnapshot snap(sent + 1, 1000);
      src.send(snap.message("full", ++sent));
    }
    for (const auto& a : src.acks(0.5)) {
      ASSERT_EQ(a.status, proto::kAckOk);
      acked = std::max<std::uint64_t>(acked, a.seq);
    }
  }
  const int status = col.wait(30);
  const std::string log = output();
  EXPECT_EQ(status, 1) << log;  // an error exit, not 128 + a signal
  EXPECT_GE(acked, 3u) << log;
  const auto at = log.find("write failed (disk full? File too large)");
  EXPECT_NE(at, std::string::npos) << log;
  EXPECT_EQ(log.find("write failed", at + 1), std::string::npos) << "one error line:\n" << log;
  collector::RecordingReader rec(recording);
  EXPECT_GE(rec.snapshots("full"), acked);
  expect_contiguous(rec, "full");
  for (std::uint64_t k = 0; k < acked; ++k) {
    RawSnapshot want(k + 1, 1000);
    ASSERT_EQ(rec.snapshot("full", k).x, want.x) << "snapshot " << k + 1;
  }
}

// What no run holds is a bad message (docs/protocol.md): a run_start with the aperture wider
// than the silo is dropped and answered "refused", so its sender stops instead of sending it
// again for ever; a snapshot with NaN positions from the run's own source is not recorded.
// A collector holds at most --max-runs runs: a client announcing runs by the thousand used
// to grow it ~1 MB a run and slow it to a crawl; beyond the limit run_starts are refused
// (an import says so, instead of "no collector answered"), and the runs within it go on.
TEST(Pipeline, UnphysicalRunStartsAndRunsBeyondMaxRunsAreRefusedSayingSo) {
  Place p("refuse");
  zmq::context_t ctx;
  auto args = p.collect_args(p.path("rec.h5"));
  args.insert(args.end(), {"--max-runs", "3"});
  Process col(args, p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  RawSource src(ctx, p.listen);
  proto::RunInfo wide = raw_info("wide");
  wide.aperture_radius = 2 * wide.silo_radius;
  src.run_start(wide);
  for (const char* id : {"r1", "r2", "r3", "r4", "r5"}) src.run_start(raw_info(id));
  std::map<std::string, std::uint32_t> status;
  src.acks_by_run(20, [&](const std::string& id, const proto::Ack& a) {
    status[id] = a.status;
    return status.size() == 6;
  });
  EXPECT_EQ(status["wide"], proto::kAckRefused);
  for (const char* id : {"r1", "r2", "r3"}) EXPECT_EQ(status[id], proto::kAckOk) << id;
  for (const char* id : {"r4", "r5"}) EXPECT_EQ(status[id], proto::kAckRefused) << id;
  // a NaN position in r1's snapshot 1: dropped; the good snapshot 1 after it is recorded
  RawSnapshot snap(1, 10);
  snap.x[4] = std::numeric_limits<double>::quiet_NaN();
  src.send(snap.message("r1", 1));
  RawSnapshot good(1, 10);
  src.send(good.message("r1", 1));
  EXPECT_FALSE(src.acks(20, [](const proto::Ack& a) { return a.seq == 1; }).empty()) << col.output();
  const std::string dump = p.path("dump.txt");
  write_dump(dump, false);
  Process imp({"import-dump", dump, "--R", "3e-3", "--H", "0.02", "--run-id", "r6", "--to", p.listen},
              p.path("import.log"));
  EXPECT_EQ(imp.wait(60), 1) << imp.output();
  EXPECT_NE(imp.output().find("refused run r6"), std::string::npos) << imp.output();
  col.signal(SIGINT);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  const std::string log = col.output();
  EXPECT_NE(log.find("run_start of run wide: run_start.aperture_radius = 0.02 m: must be < silo_radius = 0.01 m"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("snapshot.x of grain 4 = nan"), std::string::npos) << log;
  EXPECT_NE(log.find("refused run_start of run r4"), std::string::npos) << log;
  EXPECT_NE(log.find("--max-runs"), std::string::npos) << log;
  collector::RecordingReader rec(p.path("rec.h5"));
  EXPECT_EQ(rec.runs().size(), 3u);
  EXPECT_FALSE(rec.has_run("wide"));
  EXPECT_FALSE(rec.has_run("r6"));
  ASSERT_EQ(rec.snapshots("r1"), 1u);
  EXPECT_EQ(rec.snapshot("r1", 0).x, good.x);
}

// import-dump checks its options at start, before it opens a dump or waits for a collector
// (none listens here: a check made after that would say "no collector answered" after 5 s),
// one line naming the option.
TEST(Pipeline, ImportDumpOptionsAreCheckedBeforeAnyWork) {
  Place p("dumpopts");
  const std::string dump = p.path("dump.txt");
  write_dump(dump, false);
  const std::vector<std::string> base{"import-dump",       dump, "--R", "3e-3", "--H", "0.02", "--to", p.listen,
                                      "--connect-timeout", "5"};
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases{
      {{"--center", "0", "inf", "0"}, "--center"},
      {{"--rate", "-1"}, "--rate"},
      {{"--rate", "nan"}, "--rate"},
      {{"--reinsert-jump", "-1"}, "--reinsert-jump"},
      {{"--d", "inf"}, "--d"},
      {{"--gravity", "0"}, "--gravity"},
      {{"--density", "-5"}, "--density"},
      {{"--dt", "1e999"}, "--dt"},
      {{"--run-id", "a b"}, "--run-id"},
      {{"--follow", "--writer-pid", "0"}, "--writer-pid"},
  };
  for (const auto& [extra, option] : cases) {
    auto args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    Process imp(args, p.path("import.log"));
    ASSERT_EQ(imp.wait(4), 1) << option << ": " << imp.output();
    const std::string out = imp.output();
    EXPECT_TRUE(out.find("error: " + option + ":") != std::string::npos ||
                out.find("error: " + option + " ") != std::string::npos)
        << out;
  }
  Process dir({"import-dump", p.dir.string(), "--R", "3e-3", "--H", "0.02", "--to", p.listen}, p.path("dir.log"));
  ASSERT_EQ(dir.wait(4), 1) << dir.output();
  EXPECT_NE(dir.output().find(p.dir.string() + ": a directory, not a dump file"), std::string::npos) << dir.output();
}

// A dump whose radius column holds 1e300 in its third frame: the import fails at once
// naming the line, and its run ends as failed. (Its crossed mass used to be inf, sent as
// JSON null: the collector dropped every run_end and the import sent it again for ever.)
TEST(Pipeline, AnImportOfAbsurdRadiiFailsAtOnceNamingTheLine) {
  Place p("radii");
  zmq::context_t ctx;
  const std::string dump = p.path("radii.txt");
  {
    std::ofstream o(dump);
    for (int f = 0; f < 3; ++f) {
      o << "ITEM: TIMESTEP\n"
        << 1000 * (f + 1) << "\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n-0.1 0.1\n-0.1 0.1\n-0.1 0.1\n"
        << "ITEM: ATOMS id x y z vx vy vz radius\n";
      for (int i = 0; i < 2; ++i)
        o << i + 1 << " " << 0.001 * i << " 0 " << 0.01 - 0.006 * f << " 0 0 -0.1 " << (f < 2 ? "5e-4" : "1e300")
          << "\n";
    }
  }
  Process col(p.collect_args(p.path("rec.h5")), p.path("collect.log"));
  ASSERT_TRUE(eventually(20, [&] { return collector_ready(ctx, p); })) << col.output();
  Process imp({"import-dump", dump, "--R", "3e-3", "--H", "0.02", "--run-id", "radii", "--to", p.listen},
              p.path("import.log"));
  ASSERT_EQ(imp.wait(60), 1) << imp.output();
  // frame 3 starts at line 23 (11 lines a frame); its first atom is on line 32
  EXPECT_NE(imp.output().find("radii.txt:32: radius '1e300': must be in (0, 1) m"), std::string::npos) << imp.output();
  col.signal(SIGTERM);
  ASSERT_EQ(col.wait(30), 0) << col.output();
  collector::RecordingReader rec(p.path("rec.h5"));
  ASSERT_TRUE(rec.run_end("radii").has_value());
  EXPECT_EQ(rec.run_end("radii")->reason, "failed");
  EXPECT_EQ(rec.snapshots("radii"), 1u);  // frame 2 (the first is the crossings' reference)
}

}  // namespace
}  // namespace siloflow
