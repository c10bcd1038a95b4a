// The HDF5 recording: what goes through Recorder comes back exactly from
// RecordingReader; runs stay apart; a reopened file is appended to; a writer
// killed with SIGKILL at a random moment loses nothing it flushed; a full disk
// gives a clear error and keeps what was flushed.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "siloflow/collector/recording.hpp"
#include "siloflow/proto/messages.hpp"
#include "support/temp_dir.hpp"

namespace siloflow::collector {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------
// Support

using test::TempDir;

proto::RunInfo make_info(const std::string& run_id, double R) {
  proto::RunInfo i;
  i.run_id = run_id;
  i.code_version = "test";
  i.dim = 3;
  i.d = 1e-3;
  i.aperture_radius = R;
  i.silo_radius = 0.01;
  i.dt = 5e-7;
  i.snapshot_every = 2000;
  i.snapshot_interval = 1e-3;
  i.seed = 42;
  i.particles = 1000;
  i.config_toml = "[silo]\nR = " + std::to_string(R) + "\n";
  return i;
}

// A snapshot whose content is a function of (run, seq): the tests recompute it.
proto::Snapshot make_snapshot(const std::string& run_id, std::uint64_t seq, std::size_t n, bool radius = false) {
  std::mt19937_64 rng(std::hash<std::string>{}(run_id) ^ (seq * 0x9E3779B97F4A7C15ull));
  std::uniform_real_distribution<double> u(-1, 1);
  proto::Snapshot s;
  s.run_id = run_id;
  s.seq = seq;
  s.header = {static_cast<std::int64_t>(1000 * seq),
              0.001 * static_cast<double>(seq),
              0.0005 * static_cast<double>(seq),
              n,
              static_cast<std::int64_t>(seq % 7) - 2,
              1.3e-6 * static_cast<double>(seq % 7),
              0};
  for (std::size_t i = 0; i < n; ++i) {
    s.id.push_back(static_cast<std::int64_t>(3 * i + seq));
    s.x.push_back(u(rng));
    s.y.push_back(u(rng));
    s.z.push_back(u(rng));
    s.vx.push_back(u(rng));
    s.vy.push_back(u(rng));
    s.vz.push_back(u(rng));
    if (radius) s.radius.push_back(5e-4 * (1 + 0.1 * u(rng)));
  }
  return s;
}

void send_run_start(proto::Sink& sink, const proto::RunInfo& info, std::uint64_t seq = 0) {
  const std::string body = proto::run_info_json(info);
  proto::MessageView m = proto::body_message(proto::Kind::run_start, info.run_id, body);
  m.seq = seq;
  sink.write(m);
}

void send_snapshot(proto::Sink& sink, const proto::Snapshot& s) {
  std::string body;
  proto::MessageView m = proto::snapshot_message(s.run_id, s.header, proto::arrays_of(s), body);
  m.seq = s.seq;
  sink.write(m);
}

// The same snapshot sent with f32 arrays (what the snapshot keeps is what a
// reader gets back: the floats, widened).
struct F32Arrays {
  std::vector<float> x, y, z, vx, vy, vz, radius;
};
proto::Snapshot as_f32(const proto::Snapshot& s, F32Arrays& f) {
  proto::Snapshot w = s;
  const auto narrow = [](const std::vector<double>& v, std::vector<float>& out, std::vector<double>& widened) {
    out.assign(v.begin(), v.end());
    widened.assign(out.begin(), out.end());
  };
  narrow(s.x, f.x, w.x);
  narrow(s.y, f.y, w.y);
  narrow(s.z, f.z, w.z);
  narrow(s.vx, f.vx, w.vx);
  narrow(s.vy, f.vy, w.vy);
  narrow(s.vz, f.vz, w.vz);
  narrow(s.radius, f.radius, w.radius);
  return w;
}
void send_snapshot_f32(proto::Sink& sink, const proto::Snapshot& s, const F32Arrays& f) {
  std::string body = proto::snapshot_body(s.header);
  proto::MessageView m;
  m.kind = proto::Kind::snapshot;
  m.run_id = s.run_id;
  m.seq = s.seq;
  m.body = body;
  m.arrays = {proto::ArrayView::of<std::int64_t>("id", s.id), proto::ArrayView::of<float>("x", f.x),
              proto::ArrayView::of<float>("y", f.y),          proto::ArrayView::of<float>("z", f.z),
              proto::ArrayView::of<float>("vx", f.vx),        proto::ArrayView::of<float>("vy", f.vy),
              proto::ArrayView::of<float>("vz", f.vz)};
  if (!f.radius.empty()) m.arrays.push_back(proto::ArrayView::of<float>("radius", f.radius));
  sink.write(m);
}

proto::RunEnd make_end(std::int64_t snapshots) {
  proto::RunEnd e;
  e.reason = "completed";
  e.steps = 123456;
  e.time = 0.5;
  e.snapshots = snapshots;
  e.crossed = 77;
  e.crossed_mass = 77 * 1.3e-6;
  e.discharge_time = 0.25;
  return e;
}

void send_run_end(proto::Sink& sink, const std::string& run_id, const proto::RunEnd& e, std::uint64_t seq) {
  const std::string body = proto::run_end_json(e);
  proto::MessageView m = proto::body_message(proto::Kind::run_end, run_id, body);
  m.seq = seq;
  sink.write(m);
}

proto::Fields make_fields(const std::string& run_id, std::size_t nr, std::size_t nz, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  proto::Fields f;
  f.run_id = run_id;
  f.dim = 3;
  for (std::size_t i = 0; i < nr; ++i) f.r.push_back(5e-4 * static_cast<double>(i));
  for (std::size_t i = 0; i < nz; ++i) f.z.push_back(5e-4 * static_cast<double>(i) + 1e-4);
  f.r_half = 5e-4;
  f.z_half = 5e-4;
  f.kernel_width = 1e-3;
  const std::size_t bins = nr * nz;
  for (auto* v : {&f.vz_mean, &f.vz_sem, &f.density_mean, &f.density_sem, &f.packing_mean, &f.flux_mean, &f.flux_sem}) {
    for (std::size_t i = 0; i < bins; ++i) v->push_back(u(rng));
  }
  f.vz_sem[0] = std::numeric_limits<double>::quiet_NaN();  // a bin without an error
  for (auto* v : {&f.count, &f.snapshots_with_data})
    for (std::size_t i = 0; i < bins; ++i) v->push_back(static_cast<std::int64_t>(rng() % 1000));
  f.snapshots_total = static_cast<std::int64_t>(seed);
  f.snapshots_used = static_cast<std::int64_t>(seed) / 2;
  f.transient_done = seed % 2 == 0;
  f.transient_auto = true;
  f.transient_end = 0.01 * static_cast<double>(seed);
  f.averaged_time = 0.2;
  f.W = 1e-3 * u(rng);
  f.W_err = 1e-5;
  f.W_grains = 1000;
  f.W_grains_err = 10;
  f.crossed = 321;
  f.outside = 12;
  f.batch_size = 4;
  f.batches = 10;
  f.last_seq = static_cast<std::int64_t>(seed);
  f.gaps = 1;
  return f;
}

void expect_same(const proto::Snapshot& got, const proto::Snapshot& want) {
  EXPECT_EQ(got.run_id, want.run_id);
  EXPECT_EQ(got.seq, want.seq);
  EXPECT_EQ(got.header.step, want.header.step);
  EXPECT_EQ(got.header.time, want.header.time);
  EXPECT_EQ(got.header.discharge_time, want.header.discharge_time);
  EXPECT_EQ(got.header.count, want.header.count);
  EXPECT_EQ(got.header.crossed, want.header.crossed);
  EXPECT_EQ(got.header.crossed_mass, want.header.crossed_mass);
  EXPECT_EQ(got.id, want.id);
  EXPECT_EQ(got.x, want.x);
  EXPECT_EQ(got.y, want.y);
  EXPECT_EQ(got.z, want.z);
  EXPECT_EQ(got.vx, want.vx);
  EXPECT_EQ(got.vy, want.vy);
  EXPECT_EQ(got.vz, want.vz);
  EXPECT_EQ(got.radius, want.radius);
}

// Bitwise equality (NaN equals NaN).
bool same_values(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!(a[i] == b[i] || (std::isnan(a[i]) && std::isnan(b[i])))) return false;
  return true;
}

void expect_same(const proto::Fields& got, const proto::Fields& want) {
  EXPECT_EQ(got.run_id, want.run_id);
  EXPECT_EQ(got.dim, want.dim);
  EXPECT_EQ(got.r, want.r);
  EXPECT_EQ(got.z, want.z);
  EXPECT_EQ(got.r_half, want.r_half);
  EXPECT_EQ(got.z_half, want.z_half);
  EXPECT_EQ(got.kernel, want.kernel);
  EXPECT_EQ(got.kernel_width, want.kernel_width);
  EXPECT_TRUE(same_values(got.vz_mean, want.vz_mean));
  EXPECT_TRUE(same_values(got.vz_sem, want.vz_sem));
  EXPECT_TRUE(same_values(got.density_mean, want.density_mean));
  EXPECT_TRUE(same_values(got.density_sem, want.density_sem));
  EXPECT_TRUE(same_values(got.packing_mean, want.packing_mean));
  EXPECT_TRUE(same_values(got.flux_mean, want.flux_mean));
  EXPECT_TRUE(same_values(got.flux_sem, want.flux_sem));
  EXPECT_EQ(got.count, want.count);
  EXPECT_EQ(got.snapshots_with_data, want.snapshots_with_data);
  EXPECT_EQ(got.snapshots_total, want.snapshots_total);
  EXPECT_EQ(got.snapshots_used, want.snapshots_used);
  EXPECT_EQ(got.transient_done, want.transient_done);
  EXPECT_EQ(got.transient_auto, want.transient_auto);
  EXPECT_EQ(got.transient_end, want.transient_end);
  EXPECT_EQ(got.averaged_time, want.averaged_time);
  EXPECT_EQ(got.W, want.W);
  EXPECT_EQ(got.W_err, want.W_err);
  EXPECT_EQ(got.W_grains, want.W_grains);
  EXPECT_EQ(got.W_grains_err, want.W_grains_err);
  EXPECT_EQ(got.crossed, want.crossed);
  EXPECT_EQ(got.outside, want.outside);
  EXPECT_EQ(got.batch_size, want.batch_size);
  EXPECT_EQ(got.batches, want.batches);
  EXPECT_EQ(got.last_seq, want.last_seq);
  EXPECT_EQ(got.gaps, want.gaps);
}

template <class F> std::string error_of(F&& f) {
  try {
    f();
  } catch (const std::exception& e) { return e.what(); }
  return "(no exception)";
}

// The stored element size of a dataset, by the HDF5 API.
std::size_t stored_size(const std::string& path, const std::string& dataset) {
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_file_locking(fapl, 0, 1);
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl);
  H5Pclose(fapl);
  if (f < 0) return 0;
  const hid_t d = H5Dopen2(f, dataset.c_str(), H5P_DEFAULT);
  std::size_t size = 0;
  if (d >= 0) {
    const hid_t t = H5Dget_type(d);
    size = H5Tget_size(t);
    H5Tclose(t);
    H5Dclose(d);
  }
  H5Fclose(f);
  return size;
}

// ---------------------------------------------------------------------------
// Round trips

TEST(Recording, RoundTripOfRunStartSnapshotsRunEndAndFields) {
  TempDir dir;
  const std::string path = dir.file("rec.h5");
  const proto::RunInfo info = make_info("run-a", 3e-3);
  const std::vector<std::size_t> counts = {150, 0, 333, 1, 400, 257};  // chunk 128: rows cross chunks
  std::vector<proto::Snapshot> sent;
  const proto::Fields first = make_fields("run-a", 7, 5, 1), second = make_fields("run-a", 7, 5, 2);
  {
    RecordingOptions opt;
    opt.chunk = 128;
    opt.snapshot_chunk = 4;
    Recorder rec(path, opt);
    send_run_start(rec, info, 0);
    for (std::size_t k = 0; k < counts.size(); ++k) {
      sent.push_back(make_snapshot("run-a", k + 1, counts[k], true));
      send_snapshot(rec, sent.back());
      if (k == 2) rec.flush();
    }
    proto::Heartbeat hb;
    const std::string hb_body = proto::heartbeat_body(hb);
    rec.write(proto::body_message(proto::Kind::heartbeat, "run-a", hb_body));  // ignored
    rec.write_fields(first);
    rec.write_fields(second);  // same layout: rewritten in place
    send_run_end(rec, "run-a", make_end(6), 7);
    const auto runs = rec.runs();
    ASSERT_EQ(runs.size(), 1u);
    EXPECT_EQ(runs[0].snapshots, counts.size());
    EXPECT_EQ(runs[0].last_seq, 7u);
    rec.close();  // errors of the last flush surface here
  }
  const RecordingReader reader(path);
  ASSERT_EQ(reader.run_ids(), std::vector<std::string>{"run-a"});
  EXPECT_EQ(reader.run_start_json("run-a"), proto::run_info_json(info));
  const proto::RunInfo got = reader.run_info("run-a");
  EXPECT_EQ(got.run_id, "run-a");
  EXPECT_EQ(got.aperture_radius, info.aperture_radius);
  EXPECT_EQ(got.silo_radius, info.silo_radius);
  EXPECT_EQ(got.d, info.d);
  EXPECT_EQ(got.seed, info.seed);
  EXPECT_EQ(got.config_toml, info.config_toml);
  const RecordedRun& r = reader.run("run-a");
  EXPECT_EQ(r.snapshots, counts.size());
  std::uint64_t grains = 0;
  for (auto c : counts) grains += c;
  EXPECT_EQ(r.grains, grains);
  EXPECT_EQ(r.last_snapshot_seq, std::optional<std::uint64_t>(6));
  EXPECT_EQ(r.last_seq, 7u);
  EXPECT_TRUE(r.ended);
  EXPECT_TRUE(r.has_fields);
  ASSERT_EQ(reader.snapshots("run-a"), counts.size());
  for (std::size_t k = 0; k < sent.size(); ++k) {
    SCOPED_TRACE("snapshot " + std::to_string(k));
    expect_same(reader.snapshot("run-a", k), sent[k]);
  }
  EXPECT_THROW((void)reader.snapshot("run-a", counts.size()), std::out_of_range);
  const auto end = reader.run_end("run-a");
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ(end->reason, "completed");
  EXPECT_EQ(end->steps, 123456);
  EXPECT_EQ(end->snapshots, 6);
  EXPECT_EQ(end->crossed_mass, 77 * 1.3e-6);
  const auto fields = reader.fields("run-a");
  ASSERT_TRUE(fields.has_value());
  expect_same(*fields, second);
  EXPECT_EQ(stored_size(path, "/runs/run-a/x"), 8u);
}

TEST(Recording, KeepsF32ArraysAsF32) {
  TempDir dir;
  const std::string path = dir.file("rec.h5");
  std::vector<proto::Snapshot> widened;
  {
    Recorder rec(path);
    send_run_start(rec, make_info("f32", 4e-3));
    for (std::uint64_t seq = 1; seq <= 3; ++seq) {
      F32Arrays f;
      const proto::Snapshot s = make_snapshot("f32", seq, 100 + seq, seq == 3);  // radius appears at the third
      widened.push_back(as_f32(s, f));
      send_snapshot_f32(rec, s, f);
    }
    rec.close();  // errors of the last flush surface here
  }
  const RecordingReader reader(path);
  ASSERT_EQ(reader.snapshots("f32"), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    SCOPED_TRACE("snapshot " + std::to_string(k));
    expect_same(reader.snapshot("f32", k), widened[k]);
  }
  EXPECT_EQ(stored_size(path, "/runs/f32/x"), 4u);
  EXPECT_EQ(stored_size(path, "/runs/f32/vz"), 4u);
  EXPECT_EQ(stored_size(path, "/runs/f32/radius"), 4u);
  EXPECT_EQ(stored_size(path, "/runs/f32/id"), 8u);
}

TEST(Recording, InterleavedRunsStaySeparate) {
  TempDir dir;
  const std::string path = dir.file("rec.h5");
  const std::vector<std::string> ids = {"R3", "R5", "weird/id %"};
  std::map<std::string, std::vector<proto::Snapshot>> sent;
  {
    Recorder rec(path);
    for (std::size_t k = 0; k < ids.size(); ++k) send_run_start(rec, make_info(ids[k], 1e-3 * (3 + 2 * k)));
    for (std::uint64_t seq = 1; seq <= 6; ++seq)
      for (std::size_t k = 0; k < ids.size(); ++k) {
        if (k == 2 && seq % 2) continue;  // the third run sends less often
        sent[ids[k]].push_back(make_snapshot(ids[k], seq, 50 + 10 * k + seq, k == 1));
        send_snapshot(rec, sent[ids[k]].back());
        if (seq == 3) rec.flush();
      }
    rec.write_fields(make_fields("R5", 3, 4, 9));
    send_run_end(rec, "R3", make_end(6), 7);
    rec.close();  // errors of the last flush surface here
  }
  const RecordingReader reader(path);
  EXPECT_EQ(reader.run_ids(), ids);
  for (const auto& id : ids) {
    SCOPED_TRACE(id);
    ASSERT_EQ(reader.snapshots(id), sent[id].size());
    for (std::size_t k = 0; k < sent[id].size(); ++k) expect_same(reader.snapshot(id, k), sent[id][k]);
    EXPECT_EQ(reader.run_info(id).run_id, id);
  }
  EXPECT_EQ(reader.run_end("R3").has_value(), true);
  EXPECT_EQ(reader.run_end("R5").has_value(), false);
  EXPECT_EQ(reader.fields("R3").has_value(), false);
  ASSERT_TRUE(reader.fields("R5").has_value());
  expect_same(*reader.fields("R5"), make_fields("R5", 3, 4, 9));
}

TEST(Recording, ReopeningAFileAppendsToItsRuns) {
  TempDir dir;
  const std::string path = dir.file("rec.h5");
  const proto::RunInfo info = make_info("run-a", 3e-3);
  {
    Recorder rec(path);
    send_run_start(rec, info);
    for (std::uint64_t seq = 1; seq <= 3; ++seq) send_snapshot(rec, make_snapshot("run-a", seq, 200));
    rec.write_fields(make_fields("run-a", 4, 4, 3));
    rec.close();  // errors of the last flush surface here
  }
  {
    Recorder rec(path);
    const auto runs = rec.runs();
    ASSERT_EQ(runs.size(), 1u);
    EXPECT_EQ(runs[0].run_id, "run-a");
    EXPECT_EQ(runs[0].snapshots, 3u);
    EXPECT_EQ(runs[0].last_snapshot_seq, std::optional<std::uint64_t>(3));
    EXPECT_EQ(runs[0].last_seq, 3u);
    EXPECT_FALSE(runs[0].ended);
    EXPECT_EQ(runs[0].info.aperture_radius, 3e-3);
    send_run_start(rec, info);                           // the same run: accepted, not duplicated
    send_snapshot(rec, make_snapshot("run-a", 3, 200));  // re-sent: skipped
    for (std::uint64_t seq = 4; seq <= 6; ++seq) send_snapshot(rec, make_snapshot("run-a", seq, 100 + seq));
    rec.write_fields(make_fields("run-a", 4, 4, 6));
    EXPECT_EQ(rec.runs()[0].snapshots, 6u);
    proto::RunInfo other = info;
    other.aperture_radius = 4e-3;
    const std::string e = error_of([&] { send_run_start(rec, other); });
    EXPECT_NE(e.find("differs from the recorded one"), std::string::npos) << e;
    EXPECT_NE(e.find("aperture_radius"), std::string::npos) << e;
    rec.close();  // errors of the last flush surface here
  }
  const RecordingReader reader(path);
  ASSERT_EQ(reader.run_ids().size(), 1u);
  ASSERT_EQ(reader.snapshots("run-a"), 6u);
  for (std::uint64_t k = 0; k < 6; ++k)
    expect_same(reader.snapshot("run-a", k), make_snapshot("run-a", k + 1, k < 3 ? 200 : 100 + k + 1));
  expect_same(*reader.fields("run-a"), make_fields("run-a", 4, 4, 6));
}

TEST(Recording, MalformedMessagesThrowAndRecordNothing) {
  TempDir dir;
  const std::string path = dir.file("rec.h5");
  {
    Recorder rec(path);
    std::string e = error_of([&] { send_snapshot(rec, make_snapshot("nobody", 1, 10)); });
    EXPECT_NE(e.find("no run_start recorded"), std::string::npos) << e;
    send_run_start(rec, make_info("run-a", 3e-3));
    proto::Snapshot s = make_snapshot("run-a", 1, 10);
    std::string body;
    proto::MessageView m = proto::snapshot_message(s.run_id, s.header, proto::arrays_of(s), body);
    m.seq = 1;
    m.arrays[3].count = 9;  // z shorter than the header says
    EXPECT_THROW(rec.write(m), std::invalid_argument);
    e = error_of([&] { rec.write_fields(make_fields("nobody", 2, 2, 1)); });
    EXPECT_NE(e.find("fields of run nobody"), std::string::npos) << e;
    proto::Fields bad = make_fields("run-a", 2, 2, 1);
    bad.vz_mean.pop_back();
    EXPECT_THROW(rec.write_fields(bad), std::invalid_argument);
    send_snapshot(rec, make_snapshot("run-a", 2, 10));  // still recording
    rec.close();                                        // errors of the last flush surface here
  }
  const RecordingReader reader(path);
  ASSERT_EQ(reader.snapshots("run-a"), 1u);
  expect_same(reader.snapshot("run-a", 0), make_snapshot("run-a", 2, 10));
}

TEST(Recording, ASecondRecorderOnTheSameFileIsRefused) {
  TempDir dir;
  const std::string path = dir.file("rec.h5");
  Recorder a(path);
  const std::string e = error_of([&] { Recorder b(path); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("another Recorder"), std::string::npos) << e;
  {
    const RecordingReader reader(path);  // readers are welcome, also in this process
    EXPECT_TRUE(reader.run_ids().empty());
    // but a new run needs the file closed and reopened, which a reader in this
    // process prevents: a clear error, nothing lost
    const std::string busy = error_of([&] { send_run_start(a, make_info("run-a", 3e-3)); });
    EXPECT_NE(busy.find("also open elsewhere in this process"), std::string::npos) << busy;
  }
  send_run_start(a, make_info("run-a", 3e-3));
  send_snapshot(a, make_snapshot("run-a", 1, 10));
  a.flush();
  const RecordingReader reader(path);
  ASSERT_EQ(reader.snapshots("run-a"), 1u);
  expect_same(reader.snapshot("run-a", 0), make_snapshot("run-a", 1, 10));
}

// ---------------------------------------------------------------------------
// Errors

TEST(Recording, UnwritablePathGivesAnErrorNamingIt) {
  const std::string path = "/nonexistent-dir/x.h5";
  const std::string e = error_of([&] { Recorder rec(path); });
  EXPECT_EQ(e, "recording /nonexistent-dir/x.h5: cannot create the file (No such file or directory)");
}

TEST(RecordingReader, ErrorsNameTheFileAndTheProblem) {
  TempDir dir;
  std::string e = error_of([&] { RecordingReader r(dir.file("missing.h5")); });
  EXPECT_EQ(e, "recording " + dir.file("missing.h5") + ": no such file");
  std::ofstream(dir.file("text.h5")) << "not hdf5\n";
  e = error_of([&] { RecordingReader r(dir.file("text.h5")); });
  EXPECT_EQ(e, "recording " + dir.file("text.h5") + ": not an HDF5 file");
  {
    const hid_t f = H5Fcreate(dir.file("plain.h5").c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    H5Fclose(f);
  }
  e = error_of([&] { RecordingReader r(dir.file("plain.h5")); });
  EXPECT_NE(e.find("not a siloflow recording"), std::string::npos) << e;
  e = error_of([&] { Recorder r(dir.file("plain.h5")); });  // nor does the writer take it over
  EXPECT_NE(e.find("not a siloflow recording"), std::string::npos) << e;
  e = error_of([&] { Recorder r(dir.file("text.h5")); });
  EXPECT_NE(e.find("not an HDF5 file"), std::string::npos) << e;
  {
    Recorder rec(dir.file("rec.h5"));
    send_run_start(rec, make_info("R3", 3e-3));
    send_run_start(rec, make_info("R5", 5e-3));
    rec.close();  // errors of the last flush surface here
  }
  const RecordingReader r(dir.file("rec.h5"));
  e = error_of([&] { (void)r.snapshots("R4"); });
  EXPECT_EQ(e, "recording " + dir.file("rec.h5") + ": no run \"R4\" (runs: R3, R5)");
  EXPECT_EQ(r.snapshots("R3"), 0u);
  EXPECT_FALSE(r.run_end("R3").has_value());
  EXPECT_FALSE(r.fields("R3").has_value());
}

// Reads whole uint64 values from a pipe until EOF (or until `until` is reached
// when given); returns the last one (0 when none).
std::uint64_t read_reports(int fd, std::uint64_t until = 0) {
  std::uint64_t last = 0, v = 0;
  while (::read(fd, &v, sizeof v) == static_cast<ssize_t>(sizeof v)) {
    last = v;
    if (until && last >= until) break;
  }
  return last;
}

// In a child: records run "kill-A" (and from the 6th snapshot "kill-B" too),
// flushing after every snapshot and reporting the loop index flushed; fields
// every 4th snapshot. Never returns.
[[noreturn]] void record_until_killed(const std::string& path, int report_fd) {
  try {
    RecordingOptions opt;
    opt.chunk = 512;
    opt.snapshot_chunk = 16;
    Recorder rec(path, opt);
    send_run_start(rec, make_info("kill-A", 3e-3));
    for (std::uint64_t i = 1; i < 100000; ++i) {
      send_snapshot(rec, make_snapshot("kill-A", i, 200 + i % 50));
      if (i == 6) send_run_start(rec, make_info("kill-B", 5e-3));
      if (i >= 6 && i % 2 == 0) send_snapshot(rec, make_snapshot("kill-B", (i - 6) / 2 + 1, 100, true));
      if (i % 4 == 0) rec.write_fields(make_fields("kill-A", 5, 6, i));
      rec.flush();
      if (::write(report_fd, &i, sizeof i) != static_cast<ssize_t>(sizeof i)) ::_exit(3);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "child: %s\n", e.what());
    ::_exit(2);
  }
  ::_exit(0);
}

// Checks a file left by record_until_killed after `flushed` reported flushes;
// returns the snapshots of kill-A and kill-B found (-1: no kill-B).
std::pair<std::uint64_t, std::int64_t> check_killed_file(const std::string& path, std::uint64_t flushed) {
  const RecordingReader reader(path);
  const std::uint64_t a = reader.snapshots("kill-A");
  EXPECT_GE(a, flushed) << "a flushed snapshot of kill-A is missing";
  for (std::uint64_t k = 0; k < a; ++k) {
    SCOPED_TRACE("kill-A snapshot " + std::to_string(k));
    expect_same(reader.snapshot("kill-A", k), make_snapshot("kill-A", k + 1, 200 + (k + 1) % 50));
    if (::testing::Test::HasFailure()) break;
  }
  std::int64_t b = -1;  // kill-B starts in the 6th loop; it may be there before the 6th flush was reported
  if (flushed >= 6) { EXPECT_TRUE(reader.has_run("kill-B")) << "kill-B started before a reported flush"; }
  if (reader.has_run("kill-B")) {
    const std::uint64_t nb = reader.snapshots("kill-B");
    if (flushed >= 6) { EXPECT_GE(nb, (flushed - 6) / 2 + 1) << "a flushed snapshot of kill-B is missing"; }
    for (std::uint64_t k = 0; k < nb; ++k)
      expect_same(reader.snapshot("kill-B", k), make_snapshot("kill-B", k + 1, 100, true));
    b = static_cast<std::int64_t>(nb);
  }
  if (reader.run("kill-A").has_fields) {
    const auto f = reader.fields("kill-A");  // readable, of the right shape (it may mix two updates)
    EXPECT_EQ(f->r.size(), 5u);
    EXPECT_EQ(f->vz_mean.size(), 30u);
  }
  return {a, b};
}

// Runs `child(report_fd)` (which reports uint64 counts and never returns) in a forked
// child, SIGKILLs it once it has reported `at_least`, plus `delay_us`; returns the last
// count it reported. Fails the test if the child ended on its own.
template <class Child> std::uint64_t kill_after(Child child_main, std::uint64_t at_least, int delay_us) {
  int fds[2];
  if (::pipe(fds) != 0) throw std::runtime_error("pipe");
  const pid_t child = ::fork();
  if (child < 0) throw std::runtime_error("fork");
  if (child == 0) {
    ::close(fds[0]);
    child_main(fds[1]);
  }
  ::close(fds[1]);
  const std::uint64_t seen = read_reports(fds[0], at_least);
  ::usleep(static_cast<useconds_t>(delay_us));
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  const std::uint64_t reported = std::max(seen, read_reports(fds[0]));
  ::close(fds[0]);
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "the child ended on its own: " << status;
  return reported;
}

TEST(Recording, SurvivesSigkillAtARandomMomentAndIsAppendedTo) {
  TempDir dir;
  const auto seed = std::random_device{}();
  std::mt19937 rng(seed);
  SCOPED_TRACE("random seed " + std::to_string(seed));
  const auto t0 = std::chrono::steady_clock::now();
  // SILOFLOW_KILL_TRIALS=200 for a longer hunt
  const char* env = std::getenv("SILOFLOW_KILL_TRIALS");
  const int kTrials = env ? std::max(1, std::atoi(env)) : 6;
  for (int trial = 0; trial < kTrials; ++trial) {
    const std::string path = dir.file("kill" + std::to_string(trial) + ".h5");
    const std::uint64_t at_least = 2 + rng() % 12;
    const int delay_us = static_cast<int>(rng() % 3000);
    SCOPED_TRACE("trial " + std::to_string(trial) + ": kill after >= " + std::to_string(at_least) + " flushes + " +
                 std::to_string(delay_us) + " us");
    const std::uint64_t flushed = kill_after([&](int fd) { record_until_killed(path, fd); }, at_least, delay_us);
    if (HasFailure()) return;
    ASSERT_GE(flushed, at_least);
    const auto keep = [&](const char* stage) {  // a failing file is kept for inspection
      const std::string kept =
          (fs::temp_directory_path() / ("siloflow-kill-failure-" + std::to_string(trial) + ".h5")).string();
      fs::copy_file(path, kept, fs::copy_options::overwrite_existing);
      ADD_FAILURE() << stage << ": file kept at " << kept << " (" << flushed << " flushes reported)";
    };
    const auto checked = [&](const char* stage) -> std::pair<std::uint64_t, std::int64_t> {
      try {
        return check_killed_file(path, flushed);
      } catch (const std::exception& e) {  // an unreadable file
        ADD_FAILURE() << stage << ": " << e.what();
        return {0, -1};
      }
    };
    const auto [a, b] = checked("after the kill");
    if (HasFailure()) return keep("after the kill");
    try {  // a new writer takes the file over and appends
      Recorder rec(path);
      const auto runs = rec.runs();
      ASSERT_EQ(runs.size(), b >= 0 ? 2u : 1u);
      EXPECT_EQ(runs[0].snapshots, a);
      send_snapshot(rec, make_snapshot("kill-A", a + 1, 200 + (a + 1) % 50));
      send_snapshot(rec, make_snapshot("kill-A", a + 2, 200 + (a + 2) % 50));
      if (b >= 0) send_snapshot(rec, make_snapshot("kill-B", static_cast<std::uint64_t>(b) + 1, 100, true));
      rec.close();
    } catch (const std::exception& e) {
      ADD_FAILURE() << "taking the file over: " << e.what();
      return keep("at the takeover");
    }
    const auto [a2, b2] = checked("after the takeover");
    EXPECT_EQ(a2, a + 2);
    EXPECT_EQ(b2, b >= 0 ? b + 1 : b);
    if (HasFailure()) return keep("after the takeover");
    if (kTrials <= 20)
      std::printf("[ trial %d ] killed after %llu flushes (waited for %llu, +%d us): %llu + %lld snapshots recorded\n",
                  trial, static_cast<unsigned long long>(flushed), static_cast<unsigned long long>(at_least), delay_us,
                  static_cast<unsigned long long>(a), static_cast<long long>(std::max<std::int64_t>(b, 0)));
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ sigkill ] %d trials in %.2f s\n", kTrials, s);
}

// A write() that a SIGKILL interrupts stops at a page boundary (Linux copies
// into the page cache page by page and checks for a fatal signal in between),
// so a metadata block that straddles one can be left half new, half old: its
// checksum then fails for ever. The recorder makes files with paged file space
// (pages of the system's page size, at least 4 kB), where every object header
// (and every other metadata block smaller than a page) lies within one page.
TEST(Recording, ObjectHeadersDoNotStraddlePageBoundaries) {
  TempDir dir;
  const std::string path = dir.file("pages.h5");
  {
    RecordingOptions opt;
    opt.chunk = 512;
    opt.snapshot_chunk = 16;
    Recorder rec(path, opt);
    send_run_start(rec, make_info("P1", 3e-3));
    for (std::uint64_t i = 1; i <= 40; ++i) {
      send_snapshot(rec, make_snapshot("P1", i, 200 + i % 50));
      if (i == 6) send_run_start(rec, make_info("P2", 5e-3));
      if (i >= 6 && i % 2 == 0) send_snapshot(rec, make_snapshot("P2", (i - 6) / 2 + 1, 100, true));
      if (i % 4 == 0) rec.write_fields(make_fields("P1", 5, 6, i));
      rec.flush();
    }
    send_run_end(rec, "P2", make_end(18), 1000);
    rec.close();
  }
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_file_locking(fapl, 0, 1);
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl);
  H5Pclose(fapl);
  ASSERT_GE(file, 0);
  const hid_t fcpl = H5Fget_create_plist(file);
  H5F_fspace_strategy_t strategy{};
  hbool_t persist = 0;
  hsize_t threshold = 0, page = 0;
  EXPECT_GE(H5Pget_file_space_strategy(fcpl, &strategy, &persist, &threshold), 0);
  EXPECT_GE(H5Pget_file_space_page_size(fcpl, &page), 0);
  H5Pclose(fcpl);
  EXPECT_EQ(strategy, H5F_FSPACE_STRATEGY_PAGE);
  EXPECT_GE(page, 4096u);
  struct Seen {
    hsize_t page = 4096;
    std::vector<std::string> straddling;
    std::size_t objects = 0;
  } seen;
  if (page >= 4096) seen.page = page;
  const auto visit = [](hid_t, const char* name, const H5O_info_t* info, void* data) -> herr_t {
    auto& s = *static_cast<Seen*>(data);
    ++s.objects;
    const haddr_t first = info->addr, last = info->addr + info->hdr.space.total - 1;
    if (info->hdr.nchunks != 1 || first / s.page != last / s.page)
      s.straddling.push_back(std::string(name) + " (" + std::to_string(info->hdr.space.total) + " bytes at " +
                             std::to_string(first) + ", " + std::to_string(info->hdr.nchunks) + " chunks)");
    return 0;
  };
  EXPECT_GE(H5Ovisit2(file, H5_INDEX_NAME, H5_ITER_NATIVE, visit, &seen, H5O_INFO_BASIC | H5O_INFO_HDR), 0);
  H5Fclose(file);
  EXPECT_GT(seen.objects, 50u);
  std::string list;
  for (const auto& s : seen.straddling) list += "\n  " + s;
  EXPECT_TRUE(seen.straddling.empty()) << "object headers across a page boundary:" << list;
}

// A child records with its file size limited (RLIMIT_FSIZE, SIGXFSZ ignored:
// writes past the limit fail with EFBIG, as on a full disk).
void disk_full_case(const std::string& path, int compression) {
  SCOPED_TRACE("compression " + std::to_string(compression));
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(fds[0]);
    ::signal(SIGXFSZ, SIG_IGN);
    const rlimit limit{400 * 1024, 400 * 1024};
    ::setrlimit(RLIMIT_FSIZE, &limit);
    std::string message = "no error";
    try {
      RecordingOptions opt;
      opt.compression = compression;
      opt.chunk = 4096;
      Recorder rec(path, opt);
      send_run_start(rec, make_info("full", 3e-3));
      for (std::uint64_t seq = 1; seq < 1000; ++seq) {
        send_snapshot(rec, make_snapshot("full", seq, 1000));
        rec.flush();
        const std::uint64_t report = seq;
        if (::write(fds[1], &report, sizeof report) != sizeof report) ::_exit(3);
      }
    } catch (const std::runtime_error& e) { message = e.what(); }
    const std::uint64_t end = 0;  // then the message
    if (::write(fds[1], &end, sizeof end) != sizeof end) ::_exit(3);
    if (::write(fds[1], message.data(), message.size()) < 0) ::_exit(3);
    ::_exit(0);
  }
  ::close(fds[1]);
  std::uint64_t flushed = 0, v = 0;
  while (::read(fds[0], &v, sizeof v) == sizeof v && v != 0) flushed = v;
  std::string message;
  char buf[512];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) message.append(buf, static_cast<std::size_t>(n));
  ::close(fds[0]);
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  std::printf("[ disk full, compression %d ] after %llu flushed snapshots: %s\n", compression,
              static_cast<unsigned long long>(flushed), message.c_str());
  EXPECT_GE(flushed, 2u);
  EXPECT_EQ(message.find("recording " + path + ": write failed (disk full? File too large)"), 0u) << message;
  EXPECT_NE(message.find("seq"), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  std::uint64_t found = 0;
  {
    const RecordingReader reader(path);
    found = reader.snapshots("full");
    EXPECT_GE(found, flushed);
    for (std::uint64_t k = 0; k < found; ++k)
      expect_same(reader.snapshot("full", k), make_snapshot("full", k + 1, 1000));
  }
  {  // with room again, a new writer appends
    Recorder rec(path);
    send_snapshot(rec, make_snapshot("full", found + 1, 1000));
    rec.close();  // errors of the last flush surface here
  }
  const RecordingReader reader(path);
  ASSERT_EQ(reader.snapshots("full"), found + 1);
  expect_same(reader.snapshot("full", found), make_snapshot("full", found + 1, 1000));
}

// Metadata blocks larger than a page can tear at a SIGKILL (above). The chunk index of a
// dataset with one unlimited dimension is an extensible array whose data blocks outgrow a
// 4 kB page past ~4,000 chunks; the per-grain datasets are therefore rows x 1 with both
// dimensions unlimited, which HDF5 indexes with a v2 B-tree of 2 kB nodes, each within a
// page. (A kill test alone cannot show the difference: a tear needs the kill inside the
// write() of such a block, about once in thousands of kills.)
TEST(Recording, GrainChunksAreIndexedByABTreeOfSmallNodes) {
  TempDir dir;
  const std::string path = dir.file("index.h5");
  {
    RecordingOptions opt;
    opt.chunk = 16;
    Recorder rec(path, opt);
    send_run_start(rec, make_info("B", 3e-3));
    for (std::uint64_t i = 1; i <= 300; ++i) {
      send_snapshot(rec, make_snapshot("B", i, 16, i > 100));
      if (i % 50 == 0) rec.flush();
    }
    rec.close();
  }
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  for (const char* name : {"id", "x", "y", "z", "vx", "vy", "vz", "radius"}) {
    SCOPED_TRACE(name);
    const hid_t set = H5Dopen2(f, (std::string("runs/B/") + name).c_str(), H5P_DEFAULT);
    ASSERT_GE(set, 0);
    H5D_chunk_index_t index{};
    ASSERT_GE(H5Dget_chunk_index_type(set, &index), 0);
    EXPECT_EQ(index, H5D_CHUNK_IDX_BT2);
    const hid_t space = H5Dget_space(set);
    hsize_t dims[2] = {0, 0};
    EXPECT_EQ(H5Sget_simple_extent_ndims(space), 2);
    H5Sget_simple_extent_dims(space, dims, nullptr);
    EXPECT_EQ(dims[0], 300u * 16u);
    EXPECT_EQ(dims[1], 1u);
    H5Sclose(space);
    H5Dclose(set);
  }
  H5Fclose(f);
  const RecordingReader reader(path);
  EXPECT_EQ(reader.version(), kRecordingVersion);
  ASSERT_EQ(reader.snapshots("B"), 300u);
  for (const std::uint64_t k : {0u, 99u, 100u, 299u}) {
    SCOPED_TRACE("snapshot " + std::to_string(k));
    expect_same(reader.snapshot("B", k), make_snapshot("B", k + 1, 16, k + 1 > 100));
  }
}

// In a child: takes the recording over (or makes it) and appends snapshots of run "long"
// (16 grains, one chunk each) from the one after the last recorded, flushing after each
// and reporting how many the run then holds. Never returns.
[[noreturn]] void extend_until_killed(const std::string& path, int report_fd) {
  try {
    RecordingOptions opt;
    opt.chunk = 16;
    Recorder rec(path, opt);
    const auto runs = rec.runs();
    std::uint64_t next = runs.empty() ? 1 : runs[0].snapshots + 1;
    if (runs.empty()) send_run_start(rec, make_info("long", 3e-3));
    for (;; ++next) {
      send_snapshot(rec, make_snapshot("long", next, 16));
      rec.flush();
      if (::write(report_fd, &next, sizeof next) != static_cast<ssize_t>(sizeof next)) ::_exit(3);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "child: %s\n", e.what());
    ::_exit(2);
  }
}

// SIGKILLs at random moments in a run of 10,000+ snapshots (each its own chunk, so every
// per-grain chunk index holds 10,000+ entries): after each kill every reported snapshot
// is read back whole, and the next writer takes the file over and goes on. CI makes 3
// kills; SILOFLOW_LONG_KILLS=300 for a long hunt (docs/RELIABILITY.md).
TEST(Recording, SurvivesSigkillsInARunOf10000Snapshots) {
  TempDir dir;
  const auto seed = std::random_device{}();
  std::mt19937 rng(seed);
  SCOPED_TRACE("random seed " + std::to_string(seed));
  const char* env = std::getenv("SILOFLOW_LONG_KILLS");
  const int kills = env ? std::max(1, std::atoi(env)) : 3;
  const std::string path = dir.file("long.h5");
  const auto t0 = std::chrono::steady_clock::now();
  std::uint64_t recorded = 0;
  for (int k = 0; k < kills; ++k) {
    const std::uint64_t at_least = k == 0 ? 10000 + rng() % 500 : recorded + 1 + rng() % 200;
    const int delay_us = static_cast<int>(rng() % 2000);
    SCOPED_TRACE("kill " + std::to_string(k) + " after >= " + std::to_string(at_least) + " snapshots + " +
                 std::to_string(delay_us) + " us");
    const std::uint64_t flushed = kill_after([&](int fd) { extend_until_killed(path, fd); }, at_least, delay_us);
    if (HasFailure()) return;
    ASSERT_GE(flushed, at_least);
    try {
      const RecordingReader reader(path);
      const std::uint64_t n = reader.snapshots("long");
      ASSERT_GE(n, flushed) << "a flushed snapshot is missing";
      // every snapshot the last writer added (and the 50 before), whole
      for (std::uint64_t i = std::min(recorded, n) >= 50 ? std::min(recorded, n) - 50 : 0; i < n; ++i) {
        SCOPED_TRACE("snapshot " + std::to_string(i));
        expect_same(reader.snapshot("long", i), make_snapshot("long", i + 1, 16));
        if (HasFailure()) break;
      }
      recorded = n;
    } catch (const std::exception& e) {
      const std::string kept = (fs::temp_directory_path() / "siloflow-long-kill-failure.h5").string();
      fs::copy_file(path, kept, fs::copy_options::overwrite_existing);
      FAIL() << "unreadable after the kill: " << e.what() << " (file kept at " << kept << ")";
    }
    if (HasFailure()) return;
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ long sigkill ] %d kills in a run of %llu snapshots in %.1f s\n", kills,
              static_cast<unsigned long long>(recorded), s);
}

// Seconds to add `count` runs (a run_start, a snapshot, its fields, a flush each) to `rec`.
double seconds_to_add_runs(Recorder& rec, int first, int count) {
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = first; k < first + count; ++k) {
    const std::string id = "run-" + std::to_string(k);
    send_run_start(rec, make_info(id, 3e-3));
    send_snapshot(rec, make_snapshot(id, 1, 10));
    rec.write_fields(make_fields(id, 4, 4, 1));
    rec.flush();
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Many runs, each with its fields. Error messages named objects with H5Iget_name, made
// whether or not a call failed; for an object not linked yet (runs, datasets and fields are
// built unlinked, then linked) HDF5 searches the whole file for it (H5G_get_name_by_addr),
// so each new run cost a walk over every run before it (2,000 runs announced by one client:
// more than a minute in that search at the collector's exit), and at run 54 such a search
// broke the file's metadata cache ("cannot write dataset run-54/id: duplicate entry in
// cache"). A new run still reopens every run's handles (restructure): linear in the runs,
// which collect --max-runs bounds.
TEST(Recording, ManyRunsWithTheirFieldsAreRecorded) {
  TempDir dir;
  Recorder rec(dir.file("many.h5"));
  const double early = seconds_to_add_runs(rec, 0, 10);
  (void)seconds_to_add_runs(rec, 10, 70);
  const double late = seconds_to_add_runs(rec, 80, 10);
  std::printf("[ many runs ] 10 new runs in a file of 0: %.3f s, of 80: %.3f s\n", early, late);
  rec.close();
  const RecordingReader reader(dir.file("many.h5"));
  ASSERT_EQ(reader.runs().size(), 90u);
  for (const auto& r : reader.runs()) {
    EXPECT_EQ(r.snapshots, 1u) << r.run_id;
    EXPECT_TRUE(reader.fields(r.run_id).has_value()) << r.run_id;
  }
}

TEST(Recording, DiskFullGivesAClearErrorAndKeepsWhatWasFlushed) {
  TempDir dir;
  disk_full_case(dir.file("full0.h5"), 0);
  disk_full_case(dir.file("full1.h5"), 1);
}

// h5py (the interpreter of Debian's python3-h5py) reads a killed writer's file with swmr=True.
TEST(Recording, H5pyReadsTheFileOfAKilledWriterWithSwmr) {
  const char* python = "/usr/bin/python3";
  if (::access(python, X_OK) != 0 || std::system("/usr/bin/python3 -c 'import h5py' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "no h5py at /usr/bin/python3";
  TempDir dir;
  const std::string path = dir.file("kill.h5");
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(fds[0]);
    record_until_killed(path, fds[1]);
  }
  ::close(fds[1]);
  read_reports(fds[0], 8);
  ::kill(child, SIGKILL);
  ::waitpid(child, nullptr, 0);
  const std::uint64_t flushed = read_reports(fds[0]);
  ::close(fds[0]);
  const std::string out = dir.file("out.txt");
  const std::string script =
      "import h5py, sys\n"
      "f = h5py.File(sys.argv[1], 'r', swmr=True)\n"
      "g = f['runs/kill-A']\n"
      "s = g['seq'][:]\n"
      "n = int((s != 2**64 - 1).sum())\n"
      "o, c = int(g['offset'][n - 1]), int(g['count'][n - 1])\n"
      "x = g['x'][o:o + c, 0]\n"
      "print(n, g.attrs['aperture_radius'], x.shape == (c,), g['x'].attrs['units'])\n";
  std::ofstream(dir.file("check.py")) << script;
  const std::string cmd = std::string(python) + " " + dir.file("check.py") + " " + path + " > " + out + " 2>&1";
  const int rc = std::system(cmd.c_str());
  std::ifstream in(out);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_EQ(rc, 0) << text;
  std::uint64_t n = 0;
  double R = 0;
  char ok[8] = "";
  char units[8] = "";
  ASSERT_EQ(std::sscanf(text.c_str(), "%llu %lf %7s %7s", reinterpret_cast<unsigned long long*>(&n), &R, ok, units), 4)
      << text;
  EXPECT_GE(n, flushed) << text;
  EXPECT_EQ(R, 3e-3);
  EXPECT_STREQ(ok, "True");
  EXPECT_STREQ(units, "m");
}

}  // namespace
}  // namespace siloflow::collector
