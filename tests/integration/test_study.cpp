// `siloflow study` as a user runs it, on the shipped tiny-2d study (two or three
// 300-grain silos): real sims, collector and analyzer processes over ipc, real
// HDF5. End to end with its replay; a sim killed mid-run; the collector killed
// mid-study; a study interrupted with Ctrl-C and resumed; one killed outright and resumed.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "siloflow/collector/recording.hpp"
#include "siloflow/proto/zmq_io.hpp"
#include "siloflow/study/monitor.hpp"
#include "support/pipeline.hpp"
#include "support/process.hpp"
#include "support/report.hpp"

namespace siloflow {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test::eventually;
using test::expect_contiguous;
using test::expect_no_nan;
using test::pids_with_argument;
using test::Place;
using test::Process;
using test::read_json;

std::vector<std::string> study_args(const std::string& out, std::vector<std::string> sets = {}) {
  std::vector<std::string> a{"study", "--preset", "tiny-2d", "--out", out, "--http", "off"};
  for (auto& s : sets) a.insert(a.end(), {"--set", s});
  return a;
}

// runs[i][key] of the run `id` in OUT/FILE as the study is running; null while the
// file or the run is not there yet
json run_value(const std::string& out, const char* file, const std::string& id, const char* key) {
  std::ifstream in(out + "/" + file);
  if (!in) return nullptr;
  try {
    const json j = json::parse(in);  // (not a temporary: the loop would outlive it)
    for (const auto& r : j["runs"])
      if (r["run_id"] == id) return r[key];
  } catch (const json::exception&) {}
  return nullptr;
}
std::int64_t snapshots_of(const std::string& out, const std::string& id) {
  const json v = run_value(out, "report.json", id, "snapshots");
  return v.is_number() ? v.get<std::int64_t>() : 0;
}
std::string state_of(const std::string& out, const std::string& id) {
  const json v = run_value(out, "status.json", id, "state");
  return v.is_string() ? v.get<std::string>() : "";
}

// Once run `id` has 10 snapshots, SIGKILL the one stage whose command line has `needle`.
void kill_mid_run(Process& study, const std::string& out, const std::string& id, const std::string& needle) {
  ASSERT_TRUE(eventually(120, [&] { return snapshots_of(out, id) >= 10; })) << study.output();
  const auto pids = pids_with_argument(needle);
  ASSERT_EQ(pids.size(), 1u) << needle;
  ::kill(pids[0], SIGKILL);
}

// Every run in the recording ended, and holds every snapshot its sim sent, once.
void expect_complete_recording(const std::string& path, std::size_t runs) {
  collector::RecordingReader rec(path);
  ASSERT_EQ(rec.run_ids().size(), runs);
  for (const auto& id : rec.run_ids()) {
    const auto end = rec.run_end(id);
    ASSERT_TRUE(end) << id;
    EXPECT_EQ(static_cast<std::int64_t>(rec.snapshots(id)), end->snapshots) << id;
    expect_contiguous(rec, id);
  }
}

TEST(Study, TinyStudyEndToEndAndItsRecordingGivesTheSameReport) {
  Place p("study");
  const std::string out = p.path("study");
  Process st(study_args(out), p.path("study.log"));
  ASSERT_EQ(st.wait(300), 0) << st.output();
  EXPECT_NE(st.output().find("g lambda ="), std::string::npos) << st.output();
  const json r = read_json(out + "/report.json");
  expect_no_nan(r, "report");
  ASSERT_EQ(r["runs"].size(), 2u);
  for (const auto& run : r["runs"]) {
    EXPECT_LT(run["v0"].get<double>(), 0) << run.dump();
    EXPECT_GT(run["W"].get<double>(), 0) << run.dump();
    EXPECT_TRUE(run["ended"].get<bool>());
  }
  // broad physical bounds: the paper has 48.7 (2D) and 26.3 (3D) m/s^2, k2 of order 1
  ASSERT_TRUE(r["g_lambda"].is_number()) << r["notes"].dump();
  EXPECT_GT(r["g_lambda"].get<double>(), 5.0);
  EXPECT_LT(r["g_lambda"].get<double>(), 200.0);
  EXPECT_GT(r["k2"].get<double>(), -5.0);
  EXPECT_LT(r["k2"].get<double>(), 5.0);
  for (const char* f : {"v0sq_vs_R.png", "W_vs_R.svg", "recording.h5", "study.toml", "status.json",
                        "checkpoints/tiny-R3.h5", "logs/tiny-R3.log", "logs/collect.log"})
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  EXPECT_EQ(read_json(out + "/status.json")["state"], "finished");
  // each sim's progress (io.progress_file), which the views show while nothing is analysed yet
  for (const char* id : {"tiny-R3", "tiny-R4"}) {
    const json pr = read_json(out + "/progress/" + id + ".json");
    EXPECT_EQ(pr["phase"], "done") << pr.dump();
    EXPECT_GT(pr["step"].get<long>(), 0) << pr.dump();
    EXPECT_EQ(study::activity_text(out + "/progress/" + id + ".json"), "done");
  }
  expect_complete_recording(out + "/recording.h5", 2);
  EXPECT_TRUE(pids_with_argument(out).empty()) << "a stage outlived the study";

  // the recording, analysed again with the study's binning, gives the same report
  Process again({"analyze", "--from", out + "/recording.h5", "--out", p.path("replayed"), "--set",
                 "binning.transient_time=0.0", "--set", "analyze.plots=false"},
                p.path("replay.log"));
  ASSERT_EQ(again.wait(120), 0) << again.output();
  const json q = read_json(p.path("replayed/report.json"));
  for (const char* k : {"g_lambda", "g_lambda_err", "k2", "k2_err", "collapse_chi2_per_dof", "beverloo_C", "C1"})
    EXPECT_NEAR(q[k].get<double>(), r[k].get<double>(), 1e-12 * std::fabs(r[k].get<double>())) << k;
  for (std::size_t i = 0; i < 2; ++i)
    for (const char* k : {"v0", "v0_err", "W", "W_err", "a_eff00_over_g", "snapshots"})
      EXPECT_NEAR(q["runs"][i][k].get<double>(), r["runs"][i][k].get<double>(),
                  1e-12 * std::fabs(r["runs"][i][k].get<double>()))
          << k;

  // run again on the same directory, with other settings: refused, nothing touched
  Process other(study_args(out, {"study.radii_d=[5]"}), p.path("other.log"));
  EXPECT_EQ(other.wait(30), 1);
  EXPECT_NE(other.output().find("holds a study with other settings"), std::string::npos) << other.output();
  EXPECT_EQ(collector::RecordingReader(out + "/recording.h5").run_ids().size(), 2u);
}

TEST(Study, SimKilledMidRunIsReportedAndTheOtherRunFinishes) {
  Place p("killsim");
  const std::string out = p.path("study");
  Process st(study_args(out, {"study.discharge_time=0.8"}), p.path("study.log"));
  kill_mid_run(st, out, "tiny-R4", out + "/checkpoints/tiny-R4.h5");  // its sim
  ASSERT_EQ(st.wait(300), 2) << st.output();                          // 2: some runs failed
  const std::string log = st.output();
  EXPECT_NE(log.find("run tiny-R4 failed (exit status 137)"), std::string::npos) << log;
  EXPECT_NE(log.find("run tiny-R3 finished"), std::string::npos) << log;
  EXPECT_EQ(state_of(out, "tiny-R4"), "failed");
  EXPECT_EQ(state_of(out, "tiny-R3"), "finished");
  const json r = read_json(out + "/report.json");
  expect_no_nan(r, "report");
  ASSERT_EQ(r["runs"].size(), 2u);  // the killed run's fields so far are reported, not ended
  for (const auto& run : r["runs"]) EXPECT_EQ(run["ended"].get<bool>(), run["run_id"] == "tiny-R3") << run.dump();
  EXPECT_TRUE(fs::exists(out + "/v0sq_vs_R.png"));
}

TEST(Study, CollectorKilledMidStudyIsRestartedAndLosesNoSnapshot) {
  Place p("killcol");
  const std::string out = p.path("study");
  Process st(study_args(out, {"study.discharge_time=0.8"}), p.path("study.log"));
  kill_mid_run(st, out, "tiny-R3", out + "/recording.h5");  // the collector
  ASSERT_EQ(st.wait(300), 0) << st.output();
  EXPECT_NE(st.output().find("the collector stopped (exit status 137); starting it again"), std::string::npos)
      << st.output();
  EXPECT_EQ(read_json(out + "/status.json")["collector"]["restarts"], 1);
  // the sims held what the dead collector had not acknowledged, and sent it again
  expect_complete_recording(out + "/recording.h5", 2);
  const json r = read_json(out + "/report.json");
  for (const auto& run : r["runs"]) EXPECT_TRUE(run["ended"].get<bool>()) << run.dump();
}

TEST(Study, InterruptedStudyResumesWhereItStopped) {
  Place p("resume");
  const std::string out = p.path("study");
  // 1 s of discharge: tiny-R4 must still be running when the test, polling the report, sees its 10th snapshot
  const auto args = study_args(out, {"study.radii_d=[3, 4, 5]", "study.parallel=1", "study.discharge_time=1.0"});
  std::int64_t before = 0;
  {
    Process st(args, p.path("first.log"));
    ASSERT_TRUE(eventually(180, [&] {
      return state_of(out, "tiny-R3") == "finished" && snapshots_of(out, "tiny-R4") >= 10;
    })) << st.output();
    st.signal(SIGINT);  // Ctrl-C
    ASSERT_EQ(st.wait(120), 130) << st.output();
    EXPECT_TRUE(pids_with_argument(out).empty()) << "a stage outlived the study";
    collector::RecordingReader rec(out + "/recording.h5");  // readable
    ASSERT_TRUE(rec.run_end("tiny-R3"));
    EXPECT_EQ(rec.run_end("tiny-R3")->reason, "completed");
    ASSERT_TRUE(rec.run_end("tiny-R4"));
    EXPECT_EQ(rec.run_end("tiny-R4")->reason, "interrupted");
    before = static_cast<std::int64_t>(rec.snapshots("tiny-R4"));
    EXPECT_GE(before, 10);
    EXPECT_EQ(rec.run_ids().size(), 2u);  // R5 never started
  }
  const std::int64_t r3 =
      static_cast<std::int64_t>(collector::RecordingReader(out + "/recording.h5").snapshots("tiny-R3"));
  Process again(args, p.path("second.log"));
  ASSERT_EQ(again.wait(300), 0) << again.output();
  const std::string log = again.output();
  EXPECT_NE(log.find("resuming: 1 runs finished before, 2 to run (1 from a checkpoint)"), std::string::npos) << log;
  EXPECT_EQ(log.find("started run tiny-R3"), std::string::npos) << log;
  EXPECT_NE(log.find("started run tiny-R4 (R = 4 d), continuing from its checkpoint"), std::string::npos) << log;
  expect_complete_recording(out + "/recording.h5", 3);
  collector::RecordingReader rec(out + "/recording.h5");
  EXPECT_EQ(static_cast<std::int64_t>(rec.snapshots("tiny-R3")), r3) << "the finished run was not run again";
  EXPECT_GT(static_cast<std::int64_t>(rec.snapshots("tiny-R4")), before);
  EXPECT_EQ(rec.run_end("tiny-R4")->reason, "completed");
  const json r = read_json(out + "/report.json");
  ASSERT_EQ(r["runs"].size(), 3u);
  for (const auto& run : r["runs"]) EXPECT_TRUE(run["ended"].get<bool>()) << run.dump();
  EXPECT_EQ(read_json(out + "/status.json")["runs"][0]["state"], "done-before");
}

// A power cut or a batch job's end: every stage SIGKILLed at once, before any sim wrote
// a periodic checkpoint. The same command continues the run from the checkpoint its sim
// wrote as it started (under the run's own token; a fresh sim's new token would be refused
// by the recording that holds the run's first snapshots, and the run would fail).
// Runs the study `args` until tiny-R4 has 5 snapshots, then SIGKILLs every stage and the
// study at once; returns the snapshots the recording holds of tiny-R4 (not ended).
std::int64_t kill_study_outright(const std::vector<std::string>& args, const std::string& out, const Place& p) {
  Process st(args, p.path("first.log"));
  EXPECT_TRUE(eventually(180, [&] { return snapshots_of(out, "tiny-R4") >= 5; })) << st.output();
  for (const pid_t pid : pids_with_argument(out))  // the stages first: the study's death would SIGINT them
    if (pid != st.pid()) ::kill(pid, SIGKILL);
  st.signal(SIGKILL);
  EXPECT_EQ(st.wait(30), 128 + SIGKILL);
  EXPECT_TRUE(eventually(30, [&] { return pids_with_argument(out).empty(); }));
  collector::RecordingReader rec(out + "/recording.h5");
  EXPECT_FALSE(rec.run_end("tiny-R4")) << "the run was not cut off";
  return static_cast<std::int64_t>(rec.snapshots("tiny-R4"));
}

std::vector<std::string> powercut_args(const std::string& out) {
  return study_args(out, {"study.radii_d=[4]", "study.discharge_time=1.0", "study.checkpoint_snapshots=100000"});
}

TEST(Study, StudyKilledBeforeAnyPeriodicCheckpointResumesItsRuns) {
  Place p("powercut");
  const std::string out = p.path("study");
  const auto args = powercut_args(out);
  const std::int64_t before = kill_study_outright(args, out, p);
  ASSERT_GE(before, 1);
  Process again(args, p.path("second.log"));
  ASSERT_EQ(again.wait(300), 0) << again.output();
  EXPECT_NE(again.output().find("started run tiny-R4 (R = 4 d), continuing from its checkpoint"), std::string::npos)
      << again.output();
  expect_complete_recording(out + "/recording.h5", 1);
  collector::RecordingReader rec(out + "/recording.h5");
  EXPECT_GT(static_cast<std::int64_t>(rec.snapshots("tiny-R4")), before);
  EXPECT_EQ(rec.run_end("tiny-R4")->reason, "completed");
}

// `siloflow study ARGS` with umask 000, its process first binding live unix sockets at
// /tmp/siloflow-study-PID-{in,fields,req} (PID its own: the predictable paths another
// local user could take before it, as the study's sockets once were). Returns its pid.
pid_t study_beside_squatted_sockets(const std::vector<std::string>& args, const std::string& log) {
  std::vector<std::string> a{SILOFLOW_BINARY};
  a.insert(a.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid != 0) return pid;
  ::setpgid(0, 0);
  ::umask(0);
  for (const char* what : {"in", "fields", "req"}) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::snprintf(addr.sun_path, sizeof addr.sun_path, "/tmp/siloflow-study-%d-%s", static_cast<int>(::getpid()), what);
    ::unlink(addr.sun_path);
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);  // kept open over exec: live while the study runs
    if (fd < 0 || ::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0 || ::listen(fd, 8) != 0)
      ::_exit(126);
  }
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) ::_exit(126);
  ::dup2(fd, 1), ::dup2(fd, 2), ::close(fd);
  ::execv(argv[0], argv.data());
  ::_exit(127);
}

// The study's collector, analyzer and sims meet at sockets in the user's private directory
// (0700, as the default endpoints), under names no one can guess, never open to others whatever
// the umask: another local user squatting the old predictable /tmp/siloflow-study-PID-in
// stopped every study from starting (exit 1, "is in use"), and with umask 000 could connect
// and announce runs of its own into the study's recording and report.
TEST(Study, ItsSocketsArePrivateAndASquatterAtThePredictablePathsDoesNotStopIt) {
  Place p("squat");
  const std::string out = p.path("study");
  const pid_t pid = study_beside_squatted_sockets(study_args(out, {"study.radii_d=[3]", "study.discharge_time=0.3"}),
                                                  p.path("study.log"));
  ASSERT_GT(pid, 0);
  struct Reaper {  // a test that fails midway leaves no study running, and no squatted socket behind
    pid_t pid, squatted;
    ~Reaper() {
      if (pid > 0 && ::waitpid(pid, nullptr, WNOHANG) == 0) {
        ::kill(-pid, SIGKILL);
        ::waitpid(pid, nullptr, 0);
      }
      for (const char* what : {"in", "fields", "req"})
        fs::remove("/tmp/siloflow-study-" + std::to_string(squatted) + "-" + what);
    }
  } reaper{pid, pid};
  const auto log = [&] {
    std::ifstream in(p.path("study.log"));
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  };
  // while it runs: where its collector listens
  std::string listen;
  ASSERT_TRUE(eventually(120, [&] {
    for (const pid_t c : pids_with_argument(out + "/recording.h5")) {
      std::ifstream in("/proc/" + std::to_string(c) + "/cmdline");
      std::string arg, prev;
      while (std::getline(in, arg, '\0')) {
        if (prev == "--listen") listen = arg;
        prev = arg;
      }
    }
    return !listen.empty() && fs::exists(proto::resolve_endpoint(listen, false).substr(6));
  })) << log();
  EXPECT_TRUE(listen.starts_with("private://study-")) << listen;
  EXPECT_EQ(listen.find(std::to_string(pid)), std::string::npos) << "a name another user can guess: " << listen;
  const fs::path socket = proto::resolve_endpoint(listen, false).substr(6);
  struct stat st {};
  ASSERT_EQ(::lstat(socket.parent_path().c_str(), &st), 0);
  EXPECT_TRUE(S_ISDIR(st.st_mode));
  EXPECT_EQ(st.st_mode & 0777, 0700u) << socket.parent_path();
  EXPECT_EQ(st.st_uid, ::getuid());
  ASSERT_EQ(::lstat(socket.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 077, 0u) << socket << " is open to others under umask 000";
  int status = 0;
  ASSERT_TRUE(eventually(300, [&] { return ::waitpid(pid, &status, WNOHANG) == pid; })) << log();
  reaper.pid = 0;
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << log();
  expect_complete_recording(out + "/recording.h5", 1);
  EXPECT_FALSE(fs::exists(socket)) << "the study removes its sockets";
}

// The same, with the run's checkpoint removed before the resume: the run cannot be
// continued (its recorded snapshots belong to a token no sim holds any more), and the
// study says so at once, naming the checkpoint, instead of starting a sim to be refused.
TEST(Study, AResumeWhoseRunLostItsCheckpointSaysSoAtOnce) {
  Place p("lostcp");
  const std::string out = p.path("study");
  const auto args = powercut_args(out);
  ASSERT_GE(kill_study_outright(args, out, p), 1);
  ASSERT_TRUE(fs::remove(out + "/checkpoints/tiny-R4.h5"));
  Process again(args, p.path("second.log"));
  EXPECT_EQ(again.wait(120), 1) << again.output();  // its only run failed
  const std::string log = again.output();
  EXPECT_NE(log.find("run tiny-R4 cannot be continued: the recording holds its first snapshots but its checkpoint " +
                     out + "/checkpoints/tiny-R4.h5 is gone"),
            std::string::npos)
      << log;
  EXPECT_EQ(log.find("started run tiny-R4"), std::string::npos) << log;
}

// A stage asked to stop the moment it is started still stops. The supervisor catches SIGINT; its
// forked child ran that handler until it exec'd, so a SIGINT sent in between set a flag in a
// copy about to be replaced, and the stage ran on: a resumed study with nothing left to run
// waited 300 s on its analyzer (Study.AResumeWhoseRunLostItsCheckpointSaysSoAtOnce timed out).
namespace {
std::atomic<bool> g_caught{false};
extern "C" void catch_signal(int) { g_caught = true; }
}  // namespace
TEST(Study, AStageSignalledAsItStartsStops) {
  Place p("startstop");
  struct sigaction caught {
  }, before{};
  caught.sa_handler = catch_signal;
  ASSERT_EQ(::sigaction(SIGINT, &caught, &before), 0);  // as the supervisor's main does
  for (int i = 0; i < 30; ++i) {
    study::ChildProcess an({"analyze", "--fields", "ipc://" + p.path("f"), "--requests", "ipc://" + p.path("r")},
                           p.path("an.log"), SILOFLOW_BINARY);
    an.signal(SIGINT);
    const int status = an.wait(15);
    EXPECT_TRUE(status == 0 || status == 128 + SIGINT) << "start " << i << ": status " << status;
    if (status < 0) break;
  }
  ::sigaction(SIGINT, &before, nullptr);
  EXPECT_FALSE(g_caught);  // the signals went to the children only
}

TEST(Study, SharedFillStartsEveryRunFromOnePacking) {
  Place p("sharedfill");
  const std::string out = p.path("study");
  Process st(study_args(out, {"study.shared_fill=true"}), p.path("study.log"));
  ASSERT_EQ(st.wait(300), 0) << st.output();
  EXPECT_NE(st.output().find("filling and settling the shared packing"), std::string::npos) << st.output();
  ASSERT_TRUE(fs::exists(out + "/packing.h5"));
  EXPECT_EQ(read_json(out + "/progress/fill.json")["phase"], "done");
  EXPECT_FALSE(fs::exists(out + "/packing.part.h5"));
  // each run loaded that packing instead of filling its own
  for (const char* id : {"tiny-R3", "tiny-R4"}) {
    std::ifstream in(out + "/logs/" + id + ".log");
    const std::string log((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_NE(log.find("loaded 300 grains from " + out + "/packing.h5"), std::string::npos) << log;
    EXPECT_EQ(log.find("filled 300 grains"), std::string::npos) << log;
  }
  const json r = read_json(out + "/report.json");
  ASSERT_EQ(r["runs"].size(), 2u);
  for (const auto& run : r["runs"]) {
    EXPECT_GT(run["W"].get<double>(), 0) << run.dump();
    EXPECT_TRUE(run["ended"].get<bool>()) << run.dump();
  }
  expect_complete_recording(out + "/recording.h5", 2);
}

// A file where the study keeps a directory (OUT/logs), or a directory where it keeps a file
// (OUT/status.json), is named with what is wrong: they gave a raw "filesystem error: cannot
// create directories" and "basic_filebuf::underflow error reading the file" (the latter from
// the terminal view, which stopped a study the warning before had said goes on).
TEST(Study, AFileOrDirectoryInThePlaceOfTheStudysOwnIsNamed) {
  Place p("inplace");
  const std::string out = p.path("study");
  fs::create_directories(out);
  std::ofstream(out + "/logs") << "not a directory\n";
  Process st(study_args(out), p.path("study.log"));
  EXPECT_EQ(st.wait(30), 1) << st.output();
  EXPECT_NE(st.output().find(out + "/logs: not a directory (the study keeps its logs there): move it aside"),
            std::string::npos)
      << st.output();
  EXPECT_FALSE(fs::exists(out + "/recording.h5"));
  const std::string view_dir = p.path("view");
  fs::create_directories(view_dir + "/status.json");
  std::string view;
  EXPECT_NO_THROW(view = study::study_view(view_dir));
  EXPECT_NE(view.find("no study status (status.json)"), std::string::npos) << view;
}

// What the views say a sim is doing, from its progress file: the phase, how far, the ETA.
TEST(Study, ActivityTextSaysThePhaseAndTheEta) {
  Place p("activity");
  const std::string f = p.path("progress.json");
  EXPECT_EQ(study::activity_text(f), "") << "no file yet";
  std::ofstream(f) << R"({"phase": "settle", "fraction": 0.4, "eta_s": 190.0})";
  EXPECT_EQ(study::activity_text(f), "settle 40 %, ETA 3 min 10 s");
  std::ofstream(f) << R"({"phase": "discharge", "phase_time": 0.3125, "phase_length": 1.0, "eta_s": null})";
  EXPECT_EQ(study::activity_text(f), "discharge 0.312 of 1 s");
  std::ofstream(f) << R"({"phase": "settle", "fraction": "x"})";
  EXPECT_EQ(study::activity_text(f), "");
}

TEST(Study, SharedFillWithAnInitFileIsRefusedBeforeAnythingStarts) {
  Place p("sharedinit");
  const std::string out = p.path("study");
  Process st(study_args(out, {"study.shared_fill=true", "study.sim_set=[\"io.init_file=mine.csv\"]"}),
             p.path("study.log"));
  EXPECT_EQ(st.wait(30), 1);
  EXPECT_NE(st.output().find("study.shared_fill = true and [sim.io] init_file are exclusive"), std::string::npos)
      << st.output();
  EXPECT_FALSE(fs::exists(out + "/recording.h5"));
}

// A study file's sim keys may come from [study] sim_set and from [sim.*] tables at once (both
// kept), a string value in a table survives, and the resolved study (what a resume reads back
// from OUT/study.toml) parses to itself.
TEST(Study, StudyFileKeysFromEverySectionAreKeptAndTheResolvedStudyReadsBack) {
  Place p("studyfile");
  {
    std::ofstream f(p.path("s.toml"));
    f << "[study]\nname = \"t\"\nsim_preset = \"quick-2d\"\nradii_d = [3]\n"
         "sim_set = [\"particles.count=300\"]\n\n"
         "[sim.material]\ndamping = \"liggghts\"\n\n[sim.geometry]\nsilo_radius_d = 12.0\n";
  }
  Process first({"study", "--config", p.path("s.toml"), "--out", p.path("o"), "--print-config"}, p.path("first.log"));
  ASSERT_EQ(first.wait(30), 0) << first.output();
  const std::string resolved = first.output();
  for (const char* kv : {"particles.count=300", "geometry.silo_radius_d=12.0", "material.damping=\\\"liggghts\\\""})
    EXPECT_NE(resolved.find(kv), std::string::npos) << kv << " missing from\n" << resolved;
  {
    std::ofstream f(p.path("resolved.toml"));
    f << resolved;
  }
  Process again({"study", "--config", p.path("resolved.toml"), "--out", p.path("o"), "--print-config"},
                p.path("again.log"));
  ASSERT_EQ(again.wait(30), 0) << again.output();
  EXPECT_EQ(again.output(), resolved);
}

}  // namespace
}  // namespace siloflow
