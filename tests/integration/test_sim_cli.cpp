// The `siloflow` binary as a user meets it: one-line errors with a non-zero exit
// status for bad input, the time-step warning with the safe value, a real run.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "siloflow/sim/spec.hpp"
#include "support/process.hpp"

namespace {

struct Result {
  int status;
  std::string output;  // stdout and stderr
};

Result run(const std::string& args) {
  const std::string cmd = std::string(SILOFLOW_BINARY) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (p && fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int st = p ? pclose(p) : -1;
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

}  // namespace

TEST(Cli, UnphysicalValueGivesOneLineErrorAndFails) {
  const auto r = run("sim --set material.restitution=1.3");
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(r.output, "siloflow: error: material.restitution = 1.3: must be in (0, 1]\n");
}

// An initial state that cannot be this silo's is refused before any step, in one line
// naming the file and the grain (it used to run: grains overlapping by half exploded).
TEST(Cli, AnImpossibleInitStateIsRefusedBeforeAnyStep) {
  const std::string f = ::testing::TempDir() + "cli_overlap.csv";
  {
    std::FILE* o = std::fopen(f.c_str(), "w");
    ASSERT_NE(o, nullptr);
    std::fputs("x,y,z,vx,vy,vz,wx,wy,wz,d\n0,0,0.005,0,0,0,0,0,0,0.001\n0.0005,0,0.005,0,0,0,0,0,0,0.001\n", o);
    std::fclose(o);
  }
  const auto r = run("sim --preset quick-2d --set stream.enabled=false --set io.init_file=" + f);
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  EXPECT_NE(r.output.find("io.init_file " + f + ": grain id 0 (row 1"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("overlap by 0.5 of the smaller diameter"), std::string::npos) << r.output;
  std::remove(f.c_str());
}

TEST(Cli, UnknownKeyAndMissingConfigAreNamed) {
  auto r = run("sim --set geometry.radius=3");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("geometry.radius: unknown key"), std::string::npos) << r.output;
  r = run("sim --config /nonexistent/run.toml");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("/nonexistent/run.toml"), std::string::npos) << r.output;
}

TEST(Cli, HelpListsOptionsWithDefaults) {
  const auto r = run("bench --help");
  EXPECT_EQ(r.status, 0);
  for (const char* opt : {"--dim", "--particles", "--steps", "--threads"})
    EXPECT_NE(r.output.find(opt), std::string::npos) << opt;
  EXPECT_NE(r.output.find("20000"), std::string::npos) << r.output;  // default shown
}

TEST(Cli, TooLargeTimeStepIsWarnedWithTheSafeValue) {
  // quick-2d grains (E = 7.2e7 Pa) have a safe step of ~2.8e-6 s; ask for 1e-5 and
  // run a handful of steps on a tiny silo
  const auto r =
      run("sim --preset quick-2d --set particles.count=50 --set run.dt=1e-5 --set run.settle_time=1e-4 "
          "--set run.discharge_time=1e-4 --set io.progress_seconds=0");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("run.dt = 1e-05 s exceeds the safe step 2.8"), std::string::npos) << r.output;
}

TEST(Cli, SmallRunWritesItsEndState) {
  const std::string out = ::testing::TempDir() + "cli_end.csv";
  std::remove(out.c_str());
  const auto r =
      run("sim --preset quick-2d --set particles.count=100 --set run.settle_time=0.01 "
          "--set run.discharge_time=0.005 --set io.progress_seconds=0 --set io.state_file=" +
          out + " --set stream.endpoint=ipc://" + ::testing::TempDir() +
          "nobody-listens --set stream.connect_timeout=0.3 --set stream.required=false");
  EXPECT_EQ(r.status, 0) << r.output;
  // nowhere to send, and the stream not required: the sim says so once and runs unstreamed
  EXPECT_NE(r.output.find("streaming stops"), std::string::npos) << r.output;
  FILE* f = std::fopen(out.c_str(), "r");
  ASSERT_NE(f, nullptr) << r.output;
  int lines = 0;
  for (int c; (c = std::fgetc(f)) != EOF;) lines += c == '\n';
  std::fclose(f);
  EXPECT_EQ(lines, 101);  // header + 100 grains
  std::remove(out.c_str());
}

// Streaming asked for (an endpoint given sets stream.required) and no collector: the run
// stops at once instead of computing for nothing, says why and what to do, writes its end
// state and exits with status 3 (it used to run the whole discharge unstreamed and exit 0).
TEST(Cli, NoCollectorStopsARunThatRequiresItsStream) {
  const std::string out = ::testing::TempDir() + "cli_lost.csv";
  std::remove(out.c_str());
  const auto r = run(
      "sim --preset quick-2d --set particles.count=100 --set run.settle_time=0.01 "
      "--set run.discharge_time=10 --set io.progress_seconds=0 --set io.state_file=" +
      out + " --set stream.endpoint=ipc://" + ::testing::TempDir() + "nobody-listens --set stream.connect_timeout=0.3");
  EXPECT_EQ(r.status, 3) << r.output;
  EXPECT_NE(r.output.find("stream.required"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("io.restart_file"), std::string::npos) << r.output;
  FILE* f = std::fopen(out.c_str(), "r");
  ASSERT_NE(f, nullptr) << "the end state is written: " << r.output;
  std::fclose(f);
  // stopped at its first check, not after the 10 s of discharge asked for (~3.5e6 steps)
  const auto at = r.output.find("done: ");
  ASSERT_NE(at, std::string::npos) << r.output;
  EXPECT_LE(std::stol(r.output.substr(at + 6)), 100) << r.output;
  std::remove(out.c_str());
}

// --list-keys shows the values the same command line runs: a bare `siloflow sim` runs the
// quick-2d preset (2D, E = 7.2e7 Pa), so its listing shows them, line for line the values
// of --print-config; a --config file alone starts from the built-in values (3D).
TEST(Cli, ListKeysShowsTheValuesTheCommandLineRuns) {
  auto values = [](const std::string& listing) {
    std::map<std::string, std::string> m;
    std::istringstream in(listing);
    std::string line;
    while (std::getline(in, line)) {
      std::istringstream f(line);
      std::string key, type, unit, word, value;
      if (f >> key >> type >> unit >> word >> value && word == "value") m[key] = value;
    }
    return m;
  };
  auto printed = [](const std::string& toml) {  // [section] key = value
    std::map<std::string, std::string> m;
    std::istringstream in(toml);
    std::string line, section;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      if (line.front() == '[') {
        section = line.substr(1, line.find(']') - 1);
        continue;
      }
      const auto eq = line.find(" = ");
      if (eq != std::string::npos) m[section + "." + line.substr(0, eq)] = line.substr(eq + 3);
    }
    return m;
  };
  const auto bare = run("sim --list-keys"), config = run("sim --print-config");
  ASSERT_EQ(bare.status, 0) << bare.output;
  ASSERT_EQ(config.status, 0) << config.output;
  const auto listed = values(bare.output), resolved = printed(config.output);
  ASSERT_GT(listed.size(), 40u) << bare.output;
  for (const auto& [k, v] : resolved)
    if (v.find(' ') == std::string::npos) { EXPECT_EQ(listed.count(k) ? listed.at(k) : "(missing)", v) << k; }
  EXPECT_EQ(listed.at("geometry.dim"), "2");
  EXPECT_EQ(std::stod(listed.at("material.youngs_modulus")), 7.2e7);
  const auto builtin = run("sim --list-keys --config /dev/null --set particles.count=123");
  ASSERT_EQ(builtin.status, 0) << builtin.output;
  EXPECT_EQ(values(builtin.output).at("geometry.dim"), "3");
  EXPECT_EQ(values(builtin.output).at("particles.count"), "123");
}

// The inputs a hostile-input battery found accepted, or refused only after the work, or
// with a message that did not say what to fix (2026-12-20): each is now refused before
// any step, exit status non-zero, in one line naming the key or option.
TEST(Cli, InputsOnceAcceptedSilentlyAreRefusedNamingTheKey) {
  const std::string tmp = ::testing::TempDir();
  const std::string bad_section = tmp + "cli_bad_section.toml", file = tmp + "cli_a_file";
  for (const auto& p : {bad_section, file}) {
    std::FILE* o = std::fopen(p.c_str(), "w");
    ASSERT_NE(o, nullptr);
    std::fputs(p == bad_section ? "[partciles]\n" : "x\n", o);
    std::fclose(o);
  }
  const std::string fifo = tmp + "cli_fifo";
  std::remove(fifo.c_str());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string tiny = "sim --preset quick-2d --set particles.count=50 --set stream.enabled=false ";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"sim --set particles.count=0", "particles.count = 0: must be >= 1"},
      {tiny + "--set io.checkpoint_file=" + tmp + "ck.csv",
       "io.checkpoint_file = \"" + tmp + "ck.csv\": the extension"},
      {tiny + "--set io.state_file=" + tmp + "end.txt", "io.state_file = \"" + tmp + "end.txt\": the extension"},
      {tiny + "--set io.progress_file=/proc/version", "io.progress_file = \"/proc/version\": cannot make a file"},
      {tiny + "--set io.init_file=a.csv --set io.restart_file=b.h5", "io.init_file = \"a.csv\": cannot be given with"},
      {"sim --config " + bad_section, "[partciles]: unknown section"},
      {"sim --config /dev/zero", "--config /dev/zero: not a regular file"},
      {tiny + "--set io.vtk_dir=/proc/x --set io.vtk_every=100", "io.vtk_dir = \"/proc/x\": cannot make it in /proc"},
      {"collect --record " + tmp + "rec.txt", "--record " + tmp + "rec.txt: the extension must be .h5 or .hdf5"},
      {"collect --exit-when-idle nan", "--exit-when-idle: must be a finite number >= 0"},
      {"collect --listen tcp://127.0.0.1:99999 --record " + tmp + "never.h5", "PORT 0-65535"},
      {tiny + "--set stream.enabled=true --set stream.endpoint=tcp://127.0.0.1:99999", "PORT 0-65535"},
      {"bench --warmup nan", "--warmup: value nan must be a finite number > 0"},
      {"bench --steps -5", "--steps: value -5 must be a finite number > 0"},
      {"import-dump --R 0.003 --H 0.01 --window 0 " + file, "--window: Value 0 not in range 1 to 1024"},
      {"analyze --from " + file + " --out " + file, "--out " + file + ": exists and is not a directory"},
      {"study --out " + file, "--out " + file + ": exists and is not a directory"},
      // a device or a pipe as a dump (without --follow): read for ever / blocked for ever, deaf to Ctrl-C
      {"import-dump --R 0.003 --H 0.01 /dev/zero",
       "/dev/zero: not a regular file (a device, pipe or socket); a named pipe needs --follow"},
      {"import-dump --R 0.003 --H 0.01 " + fifo, fifo + ": not a regular file"},
      {"analyze --exit-when-idle nan", "analyze.exit_when_idle (--exit-when-idle) = nan: must be a finite number >= 0"},
      // a time over dt beyond int64: 0 steps, exit 0; g and the silo's width without a bound
      {tiny + "--set run.discharge_time=1e300", "run.discharge_time = 1e+300: must be at most 1e12 time steps"},
      {tiny + "--set run.settle_time=1e300", "run.settle_time = 1e+300: must be at most 1e12 time steps"},
      {tiny + "--set particles.diameter=1e-320", "the time step derived from particles.diameter"},
      {tiny + "--set run.gravity=1e308", "run.gravity = 1e+308: must be in [0, 1e5] m/s^2"},
      {tiny + "--set geometry.silo_radius_d=1e300", "geometry.silo_radius_d = 1e+300: must be in (1, 1e5]"},
      {"bench --collector --snapshots -1", "--snapshots: Value -1 not in range 1 to 1000000"},
      {"bench --collector --compression 99 --snapshots 2", "--compression: Value 99 not in range 0 to 9"},
      {"bench --threads " + std::to_string(siloflow::sim::max_threads() + 1),
       "--threads " + std::to_string(siloflow::sim::max_threads() + 1) + ": must be at most " +
           std::to_string(siloflow::sim::max_threads()) + " on this machine"},
      {"keygen --out " + tmp, "--out '" + tmp + "': give a file name prefix"},
      {"keygen --out ''", "--out '': give a file name prefix"},
      {"replay " + tmp + "cli_no_such.h5 --rate -1", "--rate: must be >= 0 and finite"},
      {"collect --record " + tmp + "cli_refused_key.h5 --control-key " + tmp, "--control-key " + tmp + ": "},
      // what to fix, named
      {"bench --particles " + std::to_string(siloflow::sim::max_grains() + 1),
       "--particles " + std::to_string(siloflow::sim::max_grains() + 1) + ": must be at most "},
      {"collect --listen foo --record " + tmp + "never.h5",
       "--listen: endpoint foo: not an endpoint (give ipc://PATH, tcp://HOST:PORT or private://NAME)"},
      {"bench --cache " + file + " --particles 300 --dim 2 --steps 10", "--cache " + file + ": not a directory"},
      {"collect --set binning.spacing_d=1e-4 --record " + tmp + "never.h5",
       "binning.spacing_d = 0.0001: must be in [0.01, 10] (diameters)"},
  };
  for (const auto& [args, expected] : cases) {
    const auto r = run(args);
    EXPECT_NE(r.status, 0) << args << "\n" << r.output;
    EXPECT_NE(r.output.find(expected), std::string::npos) << args << "\n" << r.output;
    EXPECT_LE(r.output.size(), 400u) << "one short message: " << args << "\n" << r.output;
  }
  EXPECT_FALSE(std::ifstream(tmp + "never.h5").good()) << "a refused collector makes no recording";
  EXPECT_FALSE(std::ifstream(tmp + "cli_refused_key.h5").good()) << "a refused --control-key makes no recording";
  EXPECT_FALSE(std::ifstream(tmp + ".key").good()) << "keygen --out DIR/ wrote DIR/.key";
  const std::string key = tmp + "cli_keygen_" + std::to_string(::getpid());
  ASSERT_EQ(run("keygen --out " + key).status, 0);
  const auto again = run("keygen --out " + key);
  EXPECT_NE(again.status, 0) << "a key pair in use is not replaced";
  EXPECT_NE(again.output.find(".key exists"), std::string::npos) << again.output;
  EXPECT_EQ(run("keygen --force --out " + key).status, 0);
  std::remove((key + ".key").c_str());
  std::remove((key + ".pub").c_str());
  std::remove(bad_section.c_str());
  std::remove(file.c_str());
  std::remove(fifo.c_str());
}

// A checkpoint continues only its own run: another silo width or another run id is
// refused naming the key (they used to be warnings: the grains of a 14 d silo ran on in a
// 12 d one, and a new run id was ignored, the run streamed under the old one).
TEST(Cli, ACheckpointIsRefusedForAnotherSiloOrRunId) {
  const std::string ck = ::testing::TempDir() + "cli_restart_ck.h5";
  std::remove(ck.c_str());
  const std::string base =
      "sim --preset quick-2d --set particles.count=60 --set geometry.silo_radius_d=14 --set run.settle_time=0.005 "
      "--set run.discharge_time=0.002 --set io.progress_seconds=0 --set stream.connect_timeout=0.3 "
      "--set stream.endpoint=ipc://" +
      ::testing::TempDir() + "nobody-listens --set stream.required=false ";
  auto r = run(base + "--set stream.run_id=K5 --set io.checkpoint_file=" + ck);
  ASSERT_EQ(r.status, 0) << r.output;
  r = run(base + "--set geometry.silo_radius_d=12 --set io.restart_file=" + ck);
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("geometry.silo_radius_d (14.0 -> 12.0): its grains were made for the checkpoint's value"),
            std::string::npos)
      << r.output;
  r = run(base + "--set stream.run_id=K6 --set io.restart_file=" + ck);
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("stream.run_id = \"K6\": io.restart_file " + ck + " continues run \"K5\""), std::string::npos)
      << r.output;
  r = run(base + "--set run.discharge_time=0.004 --set io.restart_file=" + ck);
  EXPECT_EQ(r.status, 0) << "the same silo continues: " << r.output;
  std::remove(ck.c_str());
}

// Ctrl-C while bench prepares its state stops it within a moment, caching nothing, with
// exit status 130 (SIGINT and SIGTERM were ignored until the preparation ended).
TEST(Cli, BenchStopsWhilePreparingWhenInterrupted) {
  siloflow::test::Process b(
      {"bench", "--dim", "2", "--particles", "400", "--steps", "100", "--warmup", "1000", "--cache", ""},
      ::testing::TempDir() + "cli_bench_int.log");
  for (int i = 0; i < 100 && b.output().find("bench: ") == std::string::npos; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::this_thread::sleep_for(std::chrono::seconds(1));  // into the preparation
  b.signal(SIGINT);
  EXPECT_EQ(b.wait(20), 130) << b.output();
  EXPECT_NE(b.output().find("interrupted while preparing the state"), std::string::npos) << b.output();
}
