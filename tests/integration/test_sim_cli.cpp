// The `siloflow` binary as a user meets it: one-line errors with a non-zero exit
// status for bad input, the time-step warning with the safe value, a real run.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <string>
#include <sys/wait.h>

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
  const auto r = run(
      "sim --preset quick-2d --set particles.count=50 --set run.dt=1e-5 --set run.settle_time=1e-4 "
      "--set run.discharge_time=1e-4 --set io.progress_seconds=0");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("run.dt = 1e-05 s exceeds the safe step 2.8"), std::string::npos) << r.output;
}

TEST(Cli, SmallRunWritesItsEndState) {
  const std::string out = ::testing::TempDir() + "cli_end.csv";
  std::remove(out.c_str());
  const auto r = run("sim --preset quick-2d --set particles.count=100 --set run.settle_time=0.01 "
                     "--set run.discharge_time=0.005 --set io.progress_seconds=0 --set io.state_file=" + out +
                     " --set stream.endpoint=ipc://" + ::testing::TempDir() + "nobody-listens --set stream.connect_timeout=0.3");
  EXPECT_EQ(r.status, 0) << r.output;
  // nowhere to send: the sim says so once and runs as without streaming
  EXPECT_NE(r.output.find("running without streaming"), std::string::npos) << r.output;
  FILE* f = std::fopen(out.c_str(), "r");
  ASSERT_NE(f, nullptr) << r.output;
  int lines = 0;
  for (int c; (c = std::fgetc(f)) != EOF;) lines += c == '\n';
  std::fclose(f);
  EXPECT_EQ(lines, 101);  // header + 100 grains
  std::remove(out.c_str());
}
