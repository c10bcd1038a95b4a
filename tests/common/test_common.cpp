// The shared library every stage uses: the configuration key table (values shown as
// TOML that reads back to the same value, nested tables, string overrides, errors that
// name the key) and the atomic file replacement (a failed write leaves the previous
// file and no temporary).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "siloflow/common/atomic_file.hpp"
#include "siloflow/common/key_table.hpp"
#include "siloflow/common/text_file.hpp"

namespace siloflow::common {
namespace {

namespace fs = std::filesystem;

struct Demo {
  double x = 0.1;
  int n = 3;
  bool on = true;
  std::string name = "a \"quoted\" \\ name";
  std::vector<double> radii{8, 10.5};
  double nested = 0;
};

const std::vector<ConfigKey<Demo>>& demo_keys() {
  // one key per line: a table
  // clang-format off
  static const std::vector<ConfigKey<Demo>> k{
      config_key<Demo>("s.x", "m", "a float", [](Demo& d) -> auto& { return d.x; }),
      config_key<Demo>("s.n", "-", "an integer", [](Demo& d) -> auto& { return d.n; }),
      config_key<Demo>("s.on", "-", "a flag", [](Demo& d) -> auto& { return d.on; }),
      config_key<Demo>("s.name", "-", "a string", [](Demo& d) -> auto& { return d.name; }),
      config_key<Demo>("s.radii", "d", "floats", [](Demo& d) -> auto& { return d.radii; }),
      config_key<Demo>("s.sub.nested", "-", "in a nested table", [](Demo& d) -> auto& { return d.nested; }),
  };
  // clang-format on
  return k;
}

std::string error_of(const auto& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) { return e.what(); }
  return "(no error)";
}

// A part's rows lifted into a table of a whole (the [binning] keys in the collector's
// and the analyze command's tables) set and show the part inside the whole, keep
// name, type, unit and meaning, and leave the rest of the whole alone.
TEST(KeyTable, LiftedRowsSetAndShowThePartInsideTheWhole) {
  struct Whole {
    int other = 5;
    Demo part;
  };
  const auto lifted = lift_keys(demo_keys(), &Whole::part);
  ASSERT_EQ(lifted.size(), demo_keys().size());
  for (std::size_t i = 0; i < lifted.size(); ++i) {
    EXPECT_EQ(lifted[i].name, demo_keys()[i].name);
    EXPECT_EQ(lifted[i].type, demo_keys()[i].type);
    EXPECT_EQ(lifted[i].unit, demo_keys()[i].unit);
    EXPECT_EQ(lifted[i].doc, demo_keys()[i].doc);
  }
  Whole w;
  apply_override(lifted, w, "s.x=2.5");
  apply_toml(lifted, w, "[s]\nn = 9\n[s.sub]\nnested = -1.5\n", "whole.toml");
  EXPECT_EQ(w.part.x, 2.5);
  EXPECT_EQ(w.part.n, 9);
  EXPECT_EQ(w.part.nested, -1.5);
  EXPECT_EQ(w.other, 5);
  EXPECT_EQ(find_key(lifted, "s.x").show(w), "2.5");
  EXPECT_EQ(error_of([&] { apply_override(lifted, w, "s.n=1.5"); }), "s.n: expected an integer");
}

TEST(KeyTable, ShownValuesReadBackExactly) {
  for (double v :
       {0.1, 0.1 + 0.2, 5e-6, 7.2e10, 1.0, -0.0, 1e-300, 123456789.123456789, std::numeric_limits<double>::max()}) {
    const std::string s = show_value(v);
    EXPECT_NE(s.find_first_of(".eE"), std::string::npos) << s << ": must read back as a float";
    EXPECT_EQ(toml::parse("v = " + s)["v"].value<double>().value(), v) << s;
  }
  Demo d;
  d.x = 0.1 + 0.2;
  Demo back{0, 0, false, "", {}, 0};
  apply_toml(demo_keys(), back, to_toml(demo_keys(), d), "round trip");
  EXPECT_EQ(back.x, d.x);
  EXPECT_EQ(back.n, d.n);
  EXPECT_EQ(back.on, d.on);
  EXPECT_EQ(back.name, d.name);
  EXPECT_EQ(back.radii, d.radii);
}

TEST(KeyTable, NestedTablesOverridesAndErrorsThatNameTheKey) {
  Demo d;
  apply_toml(demo_keys(), d, "[s]\nn = 7\n[s.sub]\nnested = 2.5\n", "demo.toml");
  EXPECT_EQ(d.n, 7);
  EXPECT_EQ(d.nested, 2.5);
  apply_override(demo_keys(), d, "s.name=run1");  // a bare word for a string key
  EXPECT_EQ(d.name, "run1");
  apply_override(demo_keys(), d, "s.name=42");  // a number, but the key is a string
  EXPECT_EQ(d.name, "42");
  apply_override(demo_keys(), d, "s.radii=[4, 6]");
  EXPECT_EQ(d.radii, (std::vector<double>{4, 6}));
  EXPECT_EQ(error_of([&] { apply_override(demo_keys(), d, "s.x=abc"); }), "s.x = abc: expected a float");
  EXPECT_EQ(error_of([&] { apply_override(demo_keys(), d, "s.n=1.5"); }), "s.n: expected an integer");
  EXPECT_EQ(error_of([&] { apply_override(demo_keys(), d, "s.n=1e12"); }), "s.n: expected an integer");
  EXPECT_EQ(error_of([&] { apply_override(demo_keys(), d, "s.n=10000000000"); }), "s.n = 10000000000: out of range");
  EXPECT_EQ(error_of([&] { apply_override(demo_keys(), d, "s.y=1", "demo --list-keys"); }),
            "s.y: unknown key (`demo --list-keys` lists them)");
  EXPECT_NE(error_of([&] { apply_override(demo_keys(), d, "s.y=1"); }).find("known: s.x, s.n"), std::string::npos);
  EXPECT_EQ(error_of([&] { apply_override(demo_keys(), d, "s.x"); }), "--set s.x: expected key=value");
  EXPECT_EQ(error_of([&] { apply_toml(demo_keys(), d, "x = 1\n", "f.toml"); }), "f.toml: x: expected a [section]");
  EXPECT_EQ(error_of([&] { apply_toml(demo_keys(), d, "[s]\nx = \n", "f.toml"); }).rfind("f.toml:2: ", 0), 0u);
}

TEST(AtomicFile, ReplacesWholeOrLeavesThePreviousFile) {
  const fs::path dir = fs::temp_directory_path() / ("siloflow_common_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path f = dir / "report.json";
  write_text_atomically(f, "first\n");
  write_text_atomically(f, "second\n");
  auto text = [&] {
    std::ifstream in(f);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  EXPECT_EQ(text(), "second\n");
  // a writer that fails half-way: the previous file stays, the temporary goes
  EXPECT_THROW(replace_atomically(f,
                                  [](const std::string& tmp) {
                                    std::ofstream(tmp) << "half";
                                    throw std::runtime_error("disk full");
                                  }),
               std::runtime_error);
  EXPECT_EQ(text(), "second\n");
  EXPECT_FALSE(fs::exists(dir / "report.json.tmp"));
  // a file in a directory that does not exist: an error naming the temporary
  try {
    write_text_atomically(dir / "no" / "such.json", "x");
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("such.json.tmp: cannot write"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace siloflow::common

// A configuration path that names a directory is refused (a directory opens as an empty
// stream on Linux, so it read as "no settings" and the run went on with the defaults).
TEST(TextFile, ADirectoryIsRefusedNamingTheOption) {
  try {
    (void)siloflow::common::read_text_file(std::filesystem::temp_directory_path().string(), "--config");
    ADD_FAILURE() << "a directory was read as a configuration";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--config"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)siloflow::common::read_text_file("/no/such/file.toml"), std::runtime_error);
}

// A device or a pipe is refused before it is opened: /dev/zero was read without end
// (memory grew until the kernel killed the sim) and a pipe blocked its open forever.
TEST(TextFile, ADeviceOrAPipeIsRefusedBeforeItIsRead) {
  const std::string fifo =
      (std::filesystem::temp_directory_path() / ("siloflow_fifo_" + std::to_string(::getpid()))).string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& path : {std::string("/dev/zero"), fifo}) {
    try {
      (void)siloflow::common::read_text_file(path, "--config");
      ADD_FAILURE() << path << " was read as a configuration";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("--config " + path + ": not a regular file"), std::string::npos) << e.what();
    }
  }
  std::filesystem::remove(fifo);
}
