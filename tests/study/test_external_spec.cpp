// A study with an external engine (study.engine, the [external] keys, external.hpp):
// what it refuses before anything starts, what it stores for a resume, and the
// command lines it gives `siloflow attach` and the engine.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include "siloflow/study/spec.hpp"

namespace {

namespace fs = std::filesystem;
using siloflow::study::StudySpec;

std::string error_of(const StudySpec& s) {
  try {
    siloflow::study::validate(s);
  } catch (const std::invalid_argument& e) { return e.what(); }
  return "";
}

struct Dir {
  fs::path p = fs::temp_directory_path() / ("siloflow-ext-" + std::to_string(::getpid()));
  Dir() { fs::create_directories(p); }
  ~Dir() { fs::remove_all(p); }
};

StudySpec from_file(const Dir& d, const std::string& toml) {
  std::ofstream(d.p / "in.silo") << "# an input\n";
  std::ofstream(d.p / "s.toml") << toml;
  StudySpec s;
  siloflow::study::apply_study_toml(s, toml, (d.p / "s.toml").string());
  return s;
}

const char* kStudy =
    "[study]\nname = \"x\"\nengine = \"liggghts\"\nradii_d = [3, 4]\n"
    "[external]\ninput = \"in.silo\"\nmpi_ranks = 2\nsilo_radius_d = 10\ndt = 5e-6\nvars = [\"N=5000\"]\n";

TEST(ExternalStudy, InputIsNamedRelativeToTheStudyFileAndTheResolvedStudyReadsBack) {
  Dir d;
  const StudySpec s = from_file(d, kStudy);
  EXPECT_EQ(s.external.input, (d.p / "in.silo").string());
  EXPECT_EQ(error_of(s), "");
  const std::string stored = siloflow::study::to_toml(s);
  EXPECT_NE(stored.find("\n[external]\ninput = "), std::string::npos) << stored;
  StudySpec back;
  siloflow::study::apply_study_toml(back, stored, "study.toml");
  EXPECT_TRUE(siloflow::study::changed_keys(s, back).empty()) << stored;
  // a study of siloflow's own sims stores no [external] section
  EXPECT_EQ(siloflow::study::to_toml(StudySpec{}).find("[external]"), std::string::npos);
}

TEST(ExternalStudy, AttachAndEngineCommandLinesCarryTheRadiusAndTheRunsFiles) {
  Dir d;
  const StudySpec s = from_file(d, kStudy);
  const auto runs = siloflow::study::study_runs(s);
  const auto a = siloflow::study::attach_arguments(s, runs[1], "ipc:///tmp/x", "/o/runs/x-R4");
  auto after = [&](const std::string& w) {
    const auto it = std::find(a.begin(), a.end(), w);
    return it == a.end() || it + 1 == a.end() ? std::string("(missing)") : *(it + 1);
  };
  EXPECT_EQ(a.front(), "attach");
  EXPECT_EQ(after("--R"), "0.0040000000000000001");  // 4 d of 1 mm, exactly as written
  EXPECT_EQ(after("--H"), "0.01");
  EXPECT_EQ(after("--dump"), "/o/runs/x-R4/dump.silo");
  EXPECT_EQ(after("--run-id"), "x-R4");
  EXPECT_EQ(after("--token-file"), "/o/runs/x-R4.token");  // outside the run directory a rerun makes afresh
  EXPECT_EQ(after("--"), "mpirun");
  EXPECT_EQ(after("-np"), "2");
  EXPECT_EQ(after("mpirun"), "-np");
  EXPECT_EQ(after("2"), "liggghts");
  EXPECT_EQ(after("-in"), (d.p / "in.silo").string());
  std::string vars;
  for (std::size_t i = 0; i + 2 < a.size(); ++i)
    if (a[i] == "-var") vars += a[i + 1] + "=" + a[i + 2] + " ";
  EXPECT_NE(vars.find("R=0.0040000000000000001 "), std::string::npos) << vars;
  EXPECT_NE(vars.find("R_d=4 "), std::string::npos) << vars;
  EXPECT_NE(vars.find("plate=/o/runs/x-R4/plate.stl "), std::string::npos) << vars;
  EXPECT_NE(vars.find("tdis=1.5 "), std::string::npos) << vars;
  EXPECT_NE(vars.find("N=5000 "), std::string::npos) << vars;
}

struct Bad {
  const char* set;  // an override, or a TOML line appended to kStudy's [external]
  const char* error_start;
};

class ExternalStudyRefuses : public ::testing::TestWithParam<Bad> {};

TEST_P(ExternalStudyRefuses, BeforeAnythingStartsNamingTheKey) {
  Dir d;
  StudySpec s = from_file(d, kStudy);
  siloflow::study::apply_study_override(s, GetParam().set);
  const std::string e = error_of(s);
  EXPECT_EQ(e.rfind(GetParam().error_start, 0), 0u) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
}

INSTANTIATE_TEST_SUITE_P(
    Keys, ExternalStudyRefuses,
    ::testing::Values(Bad{"study.engine=\"mercury\"",
                          "study.engine = \"mercury\": unknown engine (known: siloflow, "
                          "liggghts, lammps)"},
                      Bad{"external.input=\"\"", "external.input: study.engine = \"liggghts\" needs"},
                      Bad{"external.input=\"/no/such/in.silo\"", "external.input = \"/no/such/in.silo\": no such file"},
                      Bad{"external.dt=0", "external.dt = 0"},
                      Bad{"external.silo_radius_d=4", "external.silo_radius_d = 4: must exceed"},
                      Bad{"external.vars=[\"R=0.01\"]", "external.vars: R is given by the study"},
                      Bad{"external.vars=[\"N 5000\"]", "external.vars: \"N 5000\": expected NAME=VALUE"},
                      Bad{"external.mpi_ranks=0", "external.mpi_ranks = 0"},
                      Bad{"external.dump=\"a/b\"", "external.dump = \"a/b\""},
                      Bad{"external.center=[0, 0]", "external.center"},
                      Bad{"study.sim_set=[\"material.friction=0.3\"]",
                          "[sim] keys (material.friction=0.3) do not apply"},
                      Bad{"study.shared_fill=true", "study.shared_fill = true: not for study.engine"},
                      Bad{"study.engine=\"siloflow\"", "external.input = "}),
    [](const auto& info) { return "case" + std::to_string(info.index); });

// The shipped external study (studies/external): valid, its input found beside it.
TEST(ExternalStudy, TheShippedLiggghtsStudyValidates) {
  const std::string path = SILOFLOW_SOURCE_DIR "/studies/external/liggghts-ref3d.toml";
  std::ifstream in(path);
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  ASSERT_FALSE(text.empty()) << path;
  StudySpec s;
  siloflow::study::apply_study_toml(s, text, path);
  EXPECT_EQ(error_of(s), "") << path;
  EXPECT_EQ(s.engine, "liggghts");
  EXPECT_TRUE(fs::is_regular_file(s.external.input)) << s.external.input;
}

}  // namespace
