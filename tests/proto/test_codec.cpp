// The wire format: every message kind survives a round trip; a damaged message
// is rejected with an error that names what is wrong, never a crash.
#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <random>

#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/run_stream.hpp"
#include "siloflow/proto/sink.hpp"

namespace siloflow::proto {
namespace {

Snapshot make_snapshot(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  Snapshot s;
  s.run_id = "run-a";
  s.header = {123, 0.25, 0.05, n, 7, 7 * 1.3e-6, 0};
  for (std::size_t i = 0; i < n; ++i) {
    s.id.push_back(static_cast<std::int64_t>(i));
    s.x.push_back(u(rng));
    s.y.push_back(u(rng));
    s.z.push_back(u(rng));
    s.vx.push_back(u(rng));
    s.vy.push_back(u(rng));
    s.vz.push_back(u(rng));
  }
  return s;
}

// A message encoded as it travels: header frame plus owned array frames.
using Encoded = MemorySink::Stored;
Encoded encode(const MessageView& m) {
  MemorySink sink;
  sink.write(m);
  return sink.stored().front();
}

TEST(Codec, SnapshotRoundTrip) {
  const Snapshot s = make_snapshot(1000, 1);
  std::string body;
  MessageView m = snapshot_message(s.run_id, s.header, arrays_of(s), body);
  m.seq = 42;
  const Encoded e = encode(m);
  const auto frames = e.frames();
  const Decoded d = decode(frames);
  ASSERT_TRUE(d.ok) << d.error;
  EXPECT_EQ(d.message.kind, Kind::snapshot);
  EXPECT_EQ(d.message.seq, 42u);
  const Snapshot r = to_snapshot(d.message);
  EXPECT_EQ(r.run_id, "run-a");
  EXPECT_EQ(r.header.step, 123);
  EXPECT_EQ(r.header.count, 1000u);
  EXPECT_EQ(r.header.crossed, 7);
  EXPECT_EQ(r.id, s.id);
  EXPECT_EQ(r.x, s.x);
  EXPECT_EQ(r.vz, s.vz);
  EXPECT_TRUE(r.radius.empty());
}

TEST(Codec, Float32ArraysAreWidened) {
  Snapshot s = make_snapshot(10, 2);
  std::vector<float> xf(s.x.begin(), s.x.end());
  std::string body;
  MessageView m = snapshot_message(s.run_id, s.header, arrays_of(s), body);
  for (auto& a : m.arrays)
    if (a.name == "x") a = ArrayView::of<float>("x", std::span<const float>(xf));
  const Encoded e = encode(m);
  const auto frames = e.frames();
  const Decoded d = decode(frames);
  ASSERT_TRUE(d.ok) << d.error;
  const Snapshot r = to_snapshot(d.message);
  for (std::size_t i = 0; i < 10; ++i) EXPECT_EQ(r.x[i], static_cast<double>(xf[i]));
}

TEST(Codec, EveryBodyKindRoundTrips) {
  RunInfo info;
  info.run_id = "r1";
  info.dim = 2;
  info.d = 1e-3;
  info.aperture_radius = 8e-3;
  info.silo_radius = 0.1;
  info.dt = 5e-7;
  info.snapshot_every = 20000;
  info.snapshot_interval = 0.01;
  info.seed = 99;
  info.particles = 200000;
  info.config_toml = "[run]\nseed = 99\n";
  const RunInfo i2 = parse_run_info(run_info_json(info));
  EXPECT_EQ(i2.run_id, "r1");
  EXPECT_EQ(i2.dim, 2);
  EXPECT_EQ(i2.aperture_radius, 8e-3);
  EXPECT_EQ(i2.snapshot_every, 20000);
  EXPECT_EQ(i2.seed, 99u);
  EXPECT_EQ(i2.config_toml, info.config_toml);

  RunEnd end{"interrupted", 1000, 0.5, 50, 1234, 0.0123, 0.3};
  const RunEnd e2 = parse_run_end(run_end_json(end));
  EXPECT_EQ(e2.reason, "interrupted");
  EXPECT_EQ(e2.crossed, 1234);
  EXPECT_EQ(e2.discharge_time, 0.3);

  const Heartbeat hb{77, 0.125, 1700000000000000000};
  const Heartbeat h2 = parse_heartbeat_body(heartbeat_body(hb));
  EXPECT_EQ(h2.step, 77);
  EXPECT_EQ(h2.wall_unix_ns, hb.wall_unix_ns);
  const Ack a2 = parse_ack_body(ack_body(Ack{17, kAckUnknownRun, 0}));
  EXPECT_EQ(a2.seq, 17u);
  EXPECT_EQ(a2.status, kAckUnknownRun);

  // through a RunStream into a memory sink: kinds and sequence numbers
  MemorySink mem;
  RunStream rs(mem, "r1");
  rs.start(info);
  const Snapshot s = make_snapshot(5, 3);
  rs.snapshot(s.header, arrays_of(s));
  rs.heartbeat(hb);
  rs.end(end);
  const auto msgs = mem.decoded();
  ASSERT_EQ(msgs.size(), 4u);
  EXPECT_EQ(msgs[0].kind, Kind::run_start);
  EXPECT_EQ(msgs[0].seq, 0u);
  EXPECT_EQ(parse_run_info(msgs[0].body).particles, 200000);
  EXPECT_EQ(msgs[1].kind, Kind::snapshot);
  EXPECT_EQ(msgs[1].seq, 1u);
  EXPECT_EQ(msgs[2].kind, Kind::heartbeat);
  EXPECT_EQ(msgs[2].seq, 1u);
  EXPECT_EQ(msgs[3].kind, Kind::run_end);
  EXPECT_EQ(msgs[3].seq, 2u);
  for (const auto& m : msgs) EXPECT_EQ(m.run_id, "r1");
}

// What no run holds is refused as a bad message naming the field (a forged or broken source
// that owns its run used to get NaN positions, inf times and absurd counts recorded), and
// what real runs hold passes: grains below the aperture (z < 0), anywhere within a few silo
// sizes, f32 arrays, radii of polydisperse runs.
TEST(Codec, UnphysicalValuesAreRefusedNamingTheField) {
  RunInfo good;
  good.run_id = "r";
  good.d = 1e-3;
  good.aperture_radius = 3e-3;
  good.silo_radius = 2e-2;
  good.particles = 1000;
  EXPECT_NO_THROW(parse_run_info(run_info_json(good)));
  const auto info_error = [&](auto change) {
    RunInfo i = good;
    change(i);
    try {
      parse_run_info(run_info_json(i));
    } catch (const std::invalid_argument& e) { return std::string(e.what()); }
    return std::string("accepted");
  };
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NO_THROW(check_run_geometry(good));
  for (const double R : {2e-2, 5e-2}) {
    RunInfo wide = good;
    wide.aperture_radius = R;
    try {
      check_run_geometry(wide);
      ADD_FAILURE() << "R = " << R << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("run_start.aperture_radius"), std::string::npos) << e.what();
    }
  }
  RunInfo unset = good;  // no silo given: parse_run_info takes it (a field update's RunInfo), a collector not
  unset.silo_radius = 0;
  EXPECT_NO_THROW(parse_run_info(run_info_json(unset)));
  EXPECT_THROW(check_run_geometry(unset), std::invalid_argument);
  EXPECT_NE(info_error([](RunInfo& i) { i.particles = -1; }).find("run_start.particles"), std::string::npos);
  EXPECT_NE(info_error([](RunInfo& i) { i.snapshot_every = -5; }).find("run_start.snapshot_every"), std::string::npos);
  // JSON has no inf or NaN: they travel as null, a wrong type
  EXPECT_NE(info_error([&](RunInfo& i) { i.gravity = inf; }).find("run_start.gravity"), std::string::npos);
  EXPECT_NE(info_error([&](RunInfo& i) { i.density = nan; }).find("run_start.density"), std::string::npos);

  RunEnd end{"completed", 1000, 0.5, 50, 12, 1e-4, 0.3};
  EXPECT_NO_THROW(parse_run_end(run_end_json(end)));
  const auto end_error = [&](auto change) {
    RunEnd e = end;
    change(e);
    try {
      parse_run_end(run_end_json(e));
    } catch (const std::invalid_argument& x) { return std::string(x.what()); }
    return std::string("accepted");
  };
  EXPECT_NE(end_error([](RunEnd& e) { e.steps = -1; }).find("run_end.steps"), std::string::npos);
  EXPECT_NE(end_error([](RunEnd& e) { e.snapshots = -3; }).find("run_end.snapshots"), std::string::npos);
  EXPECT_NE(end_error([&](RunEnd& e) { e.crossed_mass = inf; }).find("run_end.crossed_mass"), std::string::npos);
  EXPECT_NE(end_error([](RunEnd& e) { e.crossed = std::numeric_limits<std::int64_t>::min(); }).find("run_end.crossed"),
            std::string::npos);

  Snapshot s = make_snapshot(100, 9);  // within [-1, 1] m: below the aperture too
  s.z[3] = -0.5;
  s.radius.assign(100, 5e-4);
  const auto snapshot_error = [&](auto change, bool f32 = false) {
    Snapshot t = s;
    change(t);
    std::string body;
    MessageView m = snapshot_message(t.run_id, t.header, arrays_of(t), body);
    std::vector<std::vector<float>> narrow;
    narrow.reserve(m.arrays.size());  // no reallocation: the views point into them
    if (f32)                          // the same values sent as f32
      for (auto& a : m.arrays)
        if (a.dtype == DType::f64) {
          const auto* d = static_cast<const double*>(a.data);
          narrow.emplace_back(d, d + a.count);
          a = ArrayView::of<float>(a.name, std::span<const float>(narrow.back()));
        }
    const Encoded e = encode(m);
    const auto frames = e.frames();
    const Decoded dec = decode(frames);
    EXPECT_TRUE(dec.ok) << dec.error;
    std::string viewed = "accepted", copied = "accepted";
    try {
      (void)view_snapshot(dec.message);
    } catch (const std::invalid_argument& x) { viewed = x.what(); }
    try {
      (void)to_snapshot(dec.message);
    } catch (const std::invalid_argument& x) { copied = x.what(); }
    EXPECT_EQ(viewed, copied);
    return viewed;
  };
  EXPECT_EQ(snapshot_error([](Snapshot&) {}), "accepted");
  EXPECT_EQ(snapshot_error([](Snapshot&) {}, true), "accepted");
  EXPECT_EQ(snapshot_error([](Snapshot& t) { t.x[0] = 3e5; }), "accepted");  // far out, but a silo can be that large
  EXPECT_EQ(snapshot_error([&](Snapshot& t) { t.x[7] = nan; }),
            "snapshot.x of grain 7 = nan: must be in [-1e6, 1e6] m");
  EXPECT_NE(snapshot_error([&](Snapshot& t) { t.z[99] = -inf; }).find("snapshot.z of grain 99"), std::string::npos);
  EXPECT_NE(snapshot_error([&](Snapshot& t) { t.vy[5] = inf; }, true).find("snapshot.vy of grain 5"),
            std::string::npos);
  EXPECT_NE(snapshot_error([&](Snapshot& t) { t.vz[0] = 1e300; }).find("snapshot.vz"), std::string::npos);
  EXPECT_NE(snapshot_error([&](Snapshot& t) { t.header.time = nan; }).find("snapshot.time"), std::string::npos);
  EXPECT_NE(snapshot_error([&](Snapshot& t) { t.header.discharge_time = inf; }).find("snapshot.discharge_time"),
            std::string::npos);
  EXPECT_NE(snapshot_error([&](Snapshot& t) { t.header.crossed_mass = nan; }).find("snapshot.crossed_mass"),
            std::string::npos);
  EXPECT_NE(snapshot_error([](Snapshot& t) { t.header.crossed = std::int64_t{1} << 62; }).find("snapshot.crossed ="),
            std::string::npos);
  for (const double r : {-1e-3, 0.0, 2.0, nan, inf})
    EXPECT_NE(snapshot_error([&](Snapshot& t) { t.radius[42] = r; }).find("snapshot.radius of grain 42"),
              std::string::npos)
        << r;
}

// From a run's own source: a negative step, a run_end reason no run has (a study counted any
// reason but "interrupted" as done), an array sent twice (the second x travelled unchecked):
// each refused naming it. (Discharge times before the aperture opened are negative on
// purpose: an import of a dump that starts before --open-step.)
TEST(Codec, ANegativeStepAnUnknownEndReasonAndAnArraySentTwiceAreRefused) {
  RunEnd end{"weird", 1000, 0.5, 50, 12, 1e-4, 0.3};
  try {
    parse_run_end(run_end_json(end));
    ADD_FAILURE() << "reason weird accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "run_end.reason = \"weird\": must be completed, interrupted, stopped, stream_lost or failed");
  }
  for (const char* reason : {"completed", "interrupted", "stopped", "stream_lost", "failed"}) {
    end.reason = reason;
    EXPECT_NO_THROW(parse_run_end(run_end_json(end))) << reason;
  }
  const auto refusal = [](const Snapshot& t, bool twice) {
    std::string body;
    MessageView m = snapshot_message(t.run_id, t.header, arrays_of(t), body);
    if (twice) m.arrays.push_back(m.arrays[1]);
    const Encoded e = encode(m);
    const auto frames = e.frames();
    const Decoded dec = decode(frames);
    if (!dec.ok) return "decode: " + dec.error;
    try {
      (void)view_snapshot(dec.message);
    } catch (const std::invalid_argument& x) { return std::string(x.what()); }
    return std::string("accepted");
  };
  Snapshot s = make_snapshot(10, 3);
  EXPECT_EQ(refusal(s, false), "accepted");
  EXPECT_EQ(refusal(s, true), "snapshot: array x twice");
  s.header.step = -5;
  EXPECT_EQ(refusal(s, false), "snapshot.step = -5: must be >= 0");
  s.header.step = 1;
  s.header.discharge_time = -1;
  EXPECT_EQ(refusal(s, false), "accepted");
}

std::string error_of(const Encoded& e) {
  const auto frames = e.frames();
  const Decoded d = decode(frames);
  EXPECT_FALSE(d.ok);
  return d.error;
}

TEST(Codec, NamedErrors) {
  const Snapshot s = make_snapshot(100, 4);
  std::string body;
  const MessageView m = snapshot_message(s.run_id, s.header, arrays_of(s), body);
  const Encoded good = encode(m);
  {
    Encoded e = good;
    e.header[0] = std::byte{0};
    EXPECT_NE(error_of(e).find("magic"), std::string::npos);
  }
  {
    Encoded e = good;
    e.header[4] = std::byte{9};
    EXPECT_NE(error_of(e).find("version 9"), std::string::npos);
  }
  {
    Encoded e = good;
    e.arrays[6].pop_back();  // vz short by one byte
    const std::string err = error_of(e);
    EXPECT_NE(err.find("frame 7 (vz)"), std::string::npos) << err;
  }
  {
    Encoded e = good;
    e.arrays.pop_back();
    EXPECT_NE(error_of(e).find("frames"), std::string::npos);
  }
  {
    Encoded e = good;
    e.arrays[2][17] ^= std::byte{1};
    EXPECT_NE(error_of(e).find("checksum"), std::string::npos);
  }
  {
    Encoded e = good;
    e.header.resize(20);
    EXPECT_NE(error_of(e).find("prefix"), std::string::npos);
  }
  EXPECT_THROW(parse_snapshot_body("short"), std::invalid_argument);
  EXPECT_THROW(parse_run_info("[1,2]"), std::invalid_argument);
  EXPECT_THROW(parse_run_info(R"({"dim": 4})"), std::invalid_argument);
}

// Thousands of random, truncated and bit-flipped messages: decode never
// crashes, never accepts a damaged message, and always says why.
// Run tokens: 128 random bits as 32 hex digits, never the same twice; their digest is
// BLAKE2b-256 (RFC 7693's test vector for "abc", truncated to 256 bits as libsodium's
// crypto_generichash gives it; Python: hashlib.blake2b(b"abc", digest_size=32)), and it
// survives the run_start's round trip.
TEST(RunToken, IsRandomAndItsDigestIsBlake2b256) {
  const std::string a = make_run_token(), b = make_run_token();
  ASSERT_EQ(a.size(), 32u);
  EXPECT_EQ(a.find_first_not_of("0123456789abcdef"), std::string::npos) << a;
  EXPECT_NE(a, b);
  EXPECT_EQ(token_digest("abc"), "bddd813c634239723171ef3fee98579b94964e3bb1cb3e427262c8c068d52319");
  EXPECT_EQ(token_digest(""), "");
  EXPECT_NE(token_digest(a), token_digest(b));
  RunInfo info;
  info.run_id = "r1";
  info.token_digest = token_digest(a);
  const RunInfo back = parse_run_info(run_info_json(info));
  EXPECT_EQ(back.token_digest, info.token_digest);
  EXPECT_TRUE(back.token.empty());
  info.token_digest = std::string(65, 'a');
  EXPECT_THROW(parse_run_info(run_info_json(info)), std::invalid_argument);
  info.token_digest.clear();
  info.token = "x";  // a token anyone could guess
  EXPECT_THROW(parse_run_info(run_info_json(info)), std::invalid_argument);
  info.token = a;
  EXPECT_EQ(parse_run_info(run_info_json(info)).token, a);
}

TEST(Codec, FuzzDamagedMessagesAreRejected) {
  const Snapshot s = make_snapshot(64, 5);
  std::string body;
  const MessageView m = snapshot_message(s.run_id, s.header, arrays_of(s), body);
  const Encoded good = encode(m);
  std::mt19937_64 rng(12345);
  int rejected = 0;
  for (int trial = 0; trial < 6000; ++trial) {
    Encoded e = good;
    const int mode = trial % 4;
    if (mode == 0) {  // flip 1-4 bits anywhere
      const int flips = 1 + static_cast<int>(rng() % 4);
      for (int f = 0; f < flips; ++f) {
        const std::size_t frame = rng() % (1 + e.arrays.size());
        auto& buf = frame == 0 ? e.header : e.arrays[frame - 1];
        buf[rng() % buf.size()] ^= std::byte(1u << (rng() % 8));
      }
    } else if (mode == 1) {  // truncate a frame
      const std::size_t frame = rng() % (1 + e.arrays.size());
      auto& buf = frame == 0 ? e.header : e.arrays[frame - 1];
      buf.resize(rng() % buf.size());
    } else if (mode == 2) {  // random header bytes of random length
      e.header.resize(rng() % 400);
      for (auto& b : e.header) b = std::byte(rng() & 0xff);
      if (e.header.size() >= 4 && rng() % 2) std::memcpy(e.header.data(), &kMagic, 4);
    } else {  // drop or duplicate frames
      if (rng() % 2 && !e.arrays.empty())
        e.arrays.erase(e.arrays.begin() + rng() % e.arrays.size());
      else
        e.arrays.push_back(e.arrays[rng() % e.arrays.size()]);
    }
    const auto frames = e.frames();
    const Decoded d = decode(frames);
    if (!d.ok) {
      EXPECT_FALSE(d.error.empty());
      ++rejected;
    } else {
      // bit flips that cancel (two flips of the same bit) leave the message intact
      EXPECT_EQ(e.header, good.header);
      EXPECT_EQ(e.arrays, good.arrays);
    }
  }
  EXPECT_GT(rejected, 5900);
}

}  // namespace
}  // namespace siloflow::proto
