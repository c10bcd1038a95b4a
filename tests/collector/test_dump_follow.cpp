// Frames from LAMMPS / LIGGGHTS dumps that are still being written (dump_follow.hpp):
// a growing file, a named pipe, per-frame files as they appear; gzip dumps; per-grain
// masses. Writers are real: a thread, or a forked child that is SIGKILLed.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <string>
#include <thread>

#include "siloflow/collector/dump_follow.hpp"
#include "siloflow/collector/dump_import.hpp"
#include "support/temp_dir.hpp"

namespace siloflow::collector {
namespace {

using test::TempDir;
using namespace std::chrono_literals;

// One frame of `n` grains at timestep `step` (9 header lines + n atom lines); grain i at
// z = 0.01 * step + i, with per-grain masses when `mass`.
std::string frame(std::int64_t step, int n, bool mass = false) {
  std::ostringstream o;
  o << "ITEM: TIMESTEP\n"
    << step << "\nITEM: NUMBER OF ATOMS\n"
    << n << "\nITEM: BOX BOUNDS ff ff ff\n-1 1\n-1 1\n-1 1\nITEM: ATOMS id type x y z vx vy vz" << (mass ? " mass" : "")
    << "\n";
  for (int i = 0; i < n; ++i) {
    o << i + 1 << " 1 0.001 0 " << 0.01 * static_cast<double>(step) + i << " 0 0 -0.5";
    if (mass) o << " " << 1e-6 * (i + 1);
    o << "\n";
  }
  return o.str();
}

void append(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::app) << text << std::flush;
}

void expect_frame(const DumpFrame& f, std::int64_t step, int n) {
  EXPECT_EQ(f.timestep, step);
  ASSERT_EQ(f.id.size(), static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) EXPECT_DOUBLE_EQ(f.z[i], 0.01 * static_cast<double>(step) + i) << "grain " << i;
}

FollowOptions quick(double idle = 0.4) {
  FollowOptions o;
  o.idle_timeout = idle;
  o.poll_interval = 0.01;
  return o;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) { return e.what(); }
  return "";
}

// A frame written in pieces (one cut inside an atom line) is given only once whole.
TEST(DumpFollow, AGrowingFileGivesEachFrameOnlyOnceItIsWhole) {
  TempDir dir;
  const std::string path = dir.file("dump.silo");
  append(path, frame(100, 3));
  const std::string second = frame(200, 5);
  std::thread writer([&] {
    std::this_thread::sleep_for(50ms);
    const std::size_t cut = second.find("3 1 0.001") + 6;  // inside the third atom line
    append(path, second.substr(0, cut));
    std::this_thread::sleep_for(150ms);
    append(path, second.substr(cut));
  });
  const auto src = follow_dump(path, quick());
  DumpFrame f;
  ASSERT_TRUE(src->next(f));
  expect_frame(f, 100, 3);
  ASSERT_TRUE(src->next(f));
  expect_frame(f, 200, 5);
  writer.join();
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(src->next(f));  // nothing new for the idle timeout: the writer is gone
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 300ms);
}

// A writer killed in the middle of a frame: the frames before it, then an error naming
// the file and line; the end is seen at once from the writer's pid, not after the idle time.
TEST(DumpFollow, AWriterKilledMidFrameGivesTheFramesBeforeAndAnErrorWithFileAndLine) {
  TempDir dir;
  const std::string path = dir.file("dump.silo");
  const std::string text = frame(100, 2) + frame(200, 2) + frame(300, 4);
  const std::size_t third = text.find("ITEM: TIMESTEP\n300");
  const std::size_t cut = text.find("\n3 1 0.001", third) + 1;  // the third frame's third atom line
  int go[2];
  ASSERT_EQ(::pipe(go), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    append(path, text.substr(0, cut + 5));  // then hangs, killed mid-line
    char c = 0;
    (void)!::write(go[1], &c, 1);
    ::pause();
    ::_exit(0);
  }
  char c = 0;
  ASSERT_EQ(::read(go[0], &c, 1), 1);
  ::kill(child, SIGKILL);
  ::waitpid(child, nullptr, 0);
  FollowOptions o = quick(30.0);
  o.writer_pid = child;
  const auto src = follow_dump(path, o);
  DumpFrame f;
  ASSERT_TRUE(src->next(f));
  expect_frame(f, 100, 2);
  ASSERT_TRUE(src->next(f));
  expect_frame(f, 200, 2);
  const auto t0 = std::chrono::steady_clock::now();
  const std::string e = error_of([&] { src->next(f); });
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s) << "the writer's exit was not noticed";
  // frames of 2 atoms are 11 lines: the third starts at line 23, its atom lines at 32
  EXPECT_NE(e.find("dump.silo:33: the file ends inside a frame (expected an atom line)"), std::string::npos) << e;
}

// Garbage between frames of a followed file: the frame before it, then file:line.
TEST(DumpFollow, GarbageInAFollowedFileNamesItsLine) {
  TempDir dir;
  const std::string path = dir.file("dump.silo");
  append(path, frame(100, 2) + "these are not the frames you are looking for\n" + frame(200, 2));
  const auto src = follow_dump(path, quick());
  DumpFrame f;
  ASSERT_TRUE(src->next(f));
  const std::string e = error_of([&] { src->next(f); });
  EXPECT_NE(e.find("dump.silo:12: expected 'ITEM: TIMESTEP'"), std::string::npos) << e;
}

TEST(DumpFollow, APipeEndsWhenItsWriterClosesIt) {
  TempDir dir;
  const std::string path = dir.file("dump.pipe");
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0);
  const auto src = follow_dump(path, quick(10.0));  // opened before the writer
  std::thread writer([&] {
    std::this_thread::sleep_for(100ms);
    std::ofstream o(path);
    for (int k = 1; k <= 3; ++k) {
      o << frame(100 * k, 4) << std::flush;
      std::this_thread::sleep_for(30ms);
    }
  });
  DumpFrame f;
  for (int k = 1; k <= 3; ++k) {
    ASSERT_TRUE(src->next(f)) << "frame " << k;
    expect_frame(f, 100 * k, 4);
  }
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(src->next(f));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s) << "the writer's close was not noticed";
  writer.join();
  EXPECT_NE(src->describe().find("pipe"), std::string::npos);
}

TEST(DumpFollow, APipeThatNoWriterOpensIsAnError) {
  TempDir dir;
  const std::string path = dir.file("dump.pipe");
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0);
  const auto src = follow_dump(path, quick(0.3));
  DumpFrame f;
  const std::string e = error_of([&] { src->next(f); });
  EXPECT_NE(e.find("no writer opened the pipe within"), std::string::npos) << e;
  EXPECT_NE(e.find("dump.pipe"), std::string::npos) << e;
}

void write_gz(const std::string& path, const std::string& text) {
  gzFile g = gzopen(path.c_str(), "wb");
  ASSERT_NE(g, nullptr);
  ASSERT_EQ(gzwrite(g, text.data(), static_cast<unsigned>(text.size())), static_cast<int>(text.size()));
  gzclose(g);
}

// Per-frame files (LAMMPS `dump ... dump.*.txt`): in the order of their numbers (20
// before 100), each once a later one exists; the last once the writer is gone.
TEST(DumpFollow, PerFrameFilesAreTakenInNumberOrderOnceALaterOneExists) {
  TempDir dir;
  append(dir.file("dump.100.txt"), frame(100, 3));
  append(dir.file("dump.20.txt"), frame(20, 3));
  append(dir.file("other.txt"), "not a dump");
  const auto src = follow_dump(dir.file("dump.*.txt"), quick(0.5));
  DumpFrame f;
  ASSERT_TRUE(src->next(f));
  expect_frame(f, 20, 3);
  std::thread writer([&] {
    std::this_thread::sleep_for(100ms);
    append(dir.file("dump.300.txt"), frame(300, 3));
  });
  ASSERT_TRUE(src->next(f));  // 100, once 300 exists
  expect_frame(f, 100, 3);
  ASSERT_TRUE(src->next(f));  // 300, after the idle time
  expect_frame(f, 300, 3);
  writer.join();
  EXPECT_FALSE(src->next(f));
  // and gzip per-frame files (dump custom/gz)
  TempDir gz;
  write_gz(gz.file("d.1.gz"), frame(1, 2));
  write_gz(gz.file("d.2.gz"), frame(2, 2));
  const auto zsrc = follow_dump(gz.file("d.*.gz"), quick(0.2));
  ASSERT_TRUE(zsrc->next(f));
  expect_frame(f, 1, 2);
  ASSERT_TRUE(zsrc->next(f));
  expect_frame(f, 2, 2);
  EXPECT_FALSE(zsrc->next(f));
}

TEST(DumpFollow, WhatCannotBeFollowedIsRefusedSayingWhatToGive) {
  TempDir dir;
  EXPECT_NE(error_of([&] { follow_dump(dir.file("missing.txt"), quick()); }).find("no such file"), std::string::npos);
  EXPECT_NE(error_of([&] { follow_dump(dir.file(""), quick()); }).find("is a directory"), std::string::npos);
  write_gz(dir.file("d.gz"), frame(1, 2));
  EXPECT_NE(error_of([&] { follow_dump(dir.file("d.gz"), quick()); }).find("per-frame .gz"), std::string::npos);
  EXPECT_NE(error_of([&] { follow_dump(dir.file("a*b*"), quick()); }).find("exactly one '*'"), std::string::npos);
}

TEST(DumpFiles, ReadsGzipDumpsAndNamesTheLineOfACutOffOne) {
  TempDir dir;
  write_gz(dir.file("d.gz"), frame(1, 2) + frame(2, 3));
  DumpFiles files({dir.file("d.gz")});
  DumpFrame f;
  ASSERT_TRUE(files.next(f));
  expect_frame(f, 1, 2);
  ASSERT_TRUE(files.next(f));
  expect_frame(f, 2, 3);
  EXPECT_FALSE(files.next(f));
  // a gzip file cut short: an error naming it, after the frames it holds whole
  const std::string whole = frame(1, 2) + frame(2, 400);
  write_gz(dir.file("cut.gz"), whole);
  const auto size = std::filesystem::file_size(dir.file("cut.gz"));
  std::filesystem::resize_file(dir.file("cut.gz"), size / 2);
  DumpFiles cut({dir.file("cut.gz")});
  const std::string e = error_of([&] {
    while (cut.next(f)) {}
  });
  EXPECT_NE(e.find("cut.gz:"), std::string::npos) << e;
}

// LIGGGHTS's mass column: crossings count each grain's own mass.
TEST(DumpConverter, PerGrainMassesFromTheDumpCountInTheFlowRate) {
  TempDir dir;
  append(dir.file("m.txt"), frame(1, 2, true));  // grains at z = 0.01 and 1.01 m, of 1e-6 and 2e-6 kg
  DumpFiles files({dir.file("m.txt")});
  DumpFrame below;
  ASSERT_TRUE(files.next(below));
  ASSERT_EQ(below.mass.size(), 2u);
  DumpFrame above = below;
  above.timestep = 0;
  for (auto& z : above.z) z += 10.0;
  DumpImportOptions o;
  o.aperture_radius = 3e-3;
  o.silo_radius = 0.02;
  o.center = {0, 0, 5.0};  // the aperture plane at z = 5 m
  DumpConverter conv(o);
  (void)conv.convert(above);                      // both above the plane
  const proto::Snapshot s = conv.convert(below);  // both below it
  EXPECT_EQ(s.header.crossed, 2);
  EXPECT_NEAR(s.header.crossed_mass, 3e-6, 1e-18);  // not twice the density's 1.3e-6 kg
}

// A frame of two atoms with the columns `columns` and the second atom's line `atom2`.
std::string frame_with(const std::string& columns, const std::string& atom2, const std::string& atom1) {
  return "ITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n-1 1\n-1 1\n-1 1\nITEM: ATOMS " +
         columns + "\n" + atom1 + "\n" + atom2 + "\n";
}

std::string read_error(const TempDir& dir, const std::string& text) {
  std::filesystem::remove(dir.file("v.txt"));
  append(dir.file("v.txt"), text);
  return error_of([&] {
    DumpFiles files({dir.file("v.txt")});
    DumpFrame f;
    while (files.next(f)) {}
  });
}

// Values no grain has are refused where they are read, naming the file and line (a dump of
// 1e300 radii made the crossed mass inf, which JSON carries as null: the collector refused
// every run_end of the import, which sent it again for ever).
TEST(DumpReader, ValuesNoGrainHasAreRefusedNamingTheLine) {
  TempDir dir;
  const std::string ok = "1 0 0 0.01 0 0 -0.1 5e-4 1e-6";
  const std::string cols = "id x y z vx vy vz radius mass";
  EXPECT_EQ(read_error(dir, frame_with(cols, "2 0 0 0.02 0 0 -0.1 5e-4 1e-6", ok)), "");
  const auto expect_error = [&](const std::string& atom2, const std::string& message) {
    const std::string e = read_error(dir, frame_with(cols, atom2, ok));
    EXPECT_EQ(e, dir.file("v.txt") + ":11: " + message) << atom2;
  };
  expect_error("2 0 0 0.02 0 0 -0.1 1e300 1e-6", "radius '1e300': must be in (0, 1) m");
  expect_error("2 0 0 0.02 0 0 -0.1 0 1e-6", "radius '0': must be in (0, 1) m");
  expect_error("2 0 0 0.02 0 0 -0.1 -5e-4 1e-6", "radius '-5e-4': must be in (0, 1) m");
  expect_error("2 0 0 0.02 0 0 -0.1 5e-4 0", "mass '0': must be in (0, 1e6) kg");
  expect_error("2 0 0 0.02 0 0 -0.1 5e-4 1e300", "mass '1e300': must be in (0, 1e6) kg");
  expect_error("2 2e5 0 0.02 0 0 -0.1 5e-4 1e-6", "x '2e5': must be within 1e5 m");
  expect_error("2 0 0 -1e300 0 0 -0.1 5e-4 1e-6", "z '-1e300': must be within 1e5 m");
  expect_error("2 0 0 0.02 0 0 1e9 5e-4 1e-6", "vz '1e9': must be within 1e5 m/s");
  expect_error("2 0 0 0.02 0 0 inf 5e-4 1e-6", "vz 'inf' is not a finite number");
  const std::string d =
      read_error(dir, frame_with("id x y z vx vy vz diameter", "2 0 0 0.02 0 0 -0.1 2.5", "1 0 0 0.01 0 0 -0.1 1e-3"));
  EXPECT_EQ(d, dir.file("v.txt") + ":11: diameter '2.5': must be in (0, 2) m");
}

// Dump text in an error is quoted with its control and binary bytes escaped and cut after
// 60 characters: a binary file given as a dump does not write raw bytes to the terminal.
TEST(DumpReader, EchoedDumpTextIsEscapedAndCut) {
  TempDir dir;
  std::string binary = "ITEM: TIMESTEP\n";
  binary += std::string("\x01\x1b[31m") + "\x7f" + "\xff" + "7\n";
  const std::string e = read_error(dir, binary);
  EXPECT_EQ(e, dir.file("v.txt") + ":2: timestep '\\x01\\x1b[31m\\x7f\\xff7' is not an integer");
  const std::string long_line = "ITEM: " + std::string(200, 'A') + "\n";
  const std::string l = read_error(dir, long_line);
  EXPECT_EQ(l, dir.file("v.txt") + ":1: expected 'ITEM: TIMESTEP', found 'ITEM: " + std::string(54, 'A') +
                   "' (cut at 60 of 206 bytes)");
}

TEST(DumpFiles, ADirectoryIsRefusedAtOnceNamingIt) {
  TempDir dir;
  const std::string d = dir.file("frames");
  std::filesystem::create_directories(d);
  EXPECT_EQ(error_of([&] { DumpFiles files({d}); }), d + ": a directory, not a dump file");
  EXPECT_EQ(error_of([&] { DumpReader r(d); }), d + ": a directory, not a dump file");
}

// Only a regular file is read as a dump (a pipe only with --follow): /dev/zero was read for
// ever and a named pipe with no writer blocked for ever, both deaf to Ctrl-C.
TEST(DumpFiles, ADeviceOrAPipeIsRefusedAtOnceNamingIt) {
  TempDir dir;
  const std::string pipe = dir.file("pipe");
  ASSERT_EQ(::mkfifo(pipe.c_str(), 0600), 0);
  for (const std::string& p : {std::string("/dev/zero"), pipe}) {
    const std::string why = ": not a regular file (a device, pipe or socket); a named pipe needs --follow";
    EXPECT_EQ(error_of([&] { DumpFiles files({p}); }), p + why);
    EXPECT_EQ(error_of([&] { DumpReader r(p); }), p + why);
  }
}

// A line holding binary bytes is malformed at its line, even when it starts with NUL (such a
// line was taken as blank and skipped: a dump ending in binary garbage was recorded as
// completed, and the error for a NUL line named the line after it).
TEST(DumpReader, ALineOfBinaryBytesIsRefusedAtItsLine) {
  TempDir dir;
  std::string dump = frame(1, 2) + frame(2, 2);  // 11 lines each
  dump += std::string("\x00\xff\xfe\x01ITEM: TIMESTEP\n\x00\x00\n", 22);
  EXPECT_EQ(read_error(dir, dump),
            dir.file("v.txt") + ":23: expected 'ITEM: TIMESTEP', found '\\x00\\xff\\xfe\\x01ITEM: TIMESTEP'");
  std::string nul = frame(1, 2);
  nul.replace(nul.find("ATOMS\n2\n") + 6, 1, std::string("\x00", 1));  // the number of atoms' line
  EXPECT_EQ(read_error(dir, nul), dir.file("v.txt") + ":4: number of atoms '\\x00' is not a count");
  EXPECT_EQ(read_error(dir, std::string(3 << 20, 'x')),
            dir.file("v.txt") + ":1: a line longer than 1 MiB: not a dump's text");
}

// Ctrl-C stops a reader within 4096 lines, wherever it is in the dump.
TEST(DumpReader, StopsReadingOnceItsStopFlagIsSet) {
  struct Blank final : LineSource {
    std::atomic<bool>* stop;
    std::int64_t n = 0;
    explicit Blank(std::atomic<bool>* s) : stop(s) {}
    bool line(std::string& out) override {
      out.clear();
      if (++n == 10000) stop->store(true);  // the signal arrives
      return n < 100'000'000;               // (the end of an endless input, for a reader deaf to it)
    }
  };
  std::atomic<bool> stop{false};
  auto lines = std::make_unique<Blank>(&stop);
  const Blank& b = *lines;
  DumpReader r("blank", std::move(lines));
  r.stop_when(&stop);
  DumpFrame f;
  EXPECT_THROW(r.next(f), DumpInterrupted);
  EXPECT_LT(b.n, 10000 + 4097);
}

// Each option out of its range is refused naming it, before any frame is read.
TEST(DumpConverter, OptionsOutOfRangeAreRefusedNamingTheOption) {
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  DumpImportOptions good;
  good.aperture_radius = 3e-3;
  good.silo_radius = 0.02;
  EXPECT_EQ(error_of([&] { DumpConverter c(good); }), "");
  const auto refused = [&](const std::function<void(DumpImportOptions&)>& change, const std::string& option) {
    DumpImportOptions o = good;
    change(o);
    const std::string e = error_of([&] { DumpConverter c(o); });
    EXPECT_EQ(e.rfind(option + ":", 0), 0u) << e;
  };
  refused([&](DumpImportOptions& o) { o.center = {0, inf, 0}; }, "--center");
  refused([&](DumpImportOptions& o) { o.center = {nan, 0, 0}; }, "--center");
  refused([&](DumpImportOptions& o) { o.reinsert_jump = -1; }, "--reinsert-jump");
  refused([&](DumpImportOptions& o) { o.reinsert_jump = inf; }, "--reinsert-jump");
  refused([&](DumpImportOptions& o) { o.d = inf; }, "--d");
  refused([&](DumpImportOptions& o) { o.d = 0; }, "--d");
  refused([&](DumpImportOptions& o) { o.gravity = 0; }, "--gravity");
  refused([&](DumpImportOptions& o) { o.gravity = nan; }, "--gravity");
  refused([&](DumpImportOptions& o) { o.density = inf; }, "--density");
  refused([&](DumpImportOptions& o) { o.dt = inf; }, "--dt");
  refused([&](DumpImportOptions& o) { o.dt = -1; }, "--dt");
  refused([&](DumpImportOptions& o) { o.aperture_radius = inf; }, "--R");
  refused([&](DumpImportOptions& o) { o.silo_radius = inf; }, "--H");
}

// What the collector would refuse is refused by the converter, naming the frame: a crossed
// mass that overflows (a huge density), a time that overflows (a huge --dt).
TEST(DumpConverter, ASnapshotTheCollectorWouldRefuseIsAnErrorNamingTheFrame) {
  DumpImportOptions o;
  o.aperture_radius = 3e-3;
  o.silo_radius = 0.02;
  o.density = 1e308;
  DumpFrame above;
  above.where = "d.txt:1";
  above.timestep = 1;
  above.id = {1};
  above.x = above.y = above.vx = above.vy = above.vz = {0};
  above.z = {0.01};
  above.radius = {0.9};
  DumpFrame below = above;
  below.where = "d.txt:12";
  below.timestep = 2;
  below.z = {-0.01};
  DumpConverter conv(o);
  (void)conv.convert(above);
  const std::string e = error_of([&] { (void)conv.convert(below); });
  EXPECT_EQ(e.rfind("d.txt:12: dump timestep 2: the crossed mass is not finite", 0), 0u) << e;
  o.density = 2500;
  o.dt = 1e300;
  DumpConverter slow(o);
  above.timestep = 1'000'000'000;
  const std::string t = error_of([&] { (void)slow.convert(above); });
  EXPECT_EQ(t.rfind("d.txt:1: dump timestep 1000000000: snapshot.time: must be finite", 0), 0u) << t;
}

}  // namespace
}  // namespace siloflow::collector
