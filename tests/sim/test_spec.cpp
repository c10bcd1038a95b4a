// SimSpec: TOML and --set parsing, refusal of unknown keys, wrong types and
// unphysical values (one-line errors naming the key), presets, time step rules.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "siloflow/sim/contact/laws.hpp"
#include "siloflow/sim/spec.hpp"

using namespace siloflow::sim;

namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) { return e.what(); }
  return "";
}

}  // namespace

TEST(Spec, PresetsParseAndValidate) {
  for (const auto& name : preset_names()) {
    SCOPED_TRACE(name);
    const SimSpec s = spec_from_preset(name);
    EXPECT_NO_THROW(validate(s));
  }
  for (const char* name : {"quick-2d", "quick-3d", "paper-2d", "paper-3d"}) {
    const auto names = preset_names();
    EXPECT_NE(std::find(names.begin(), names.end(), name), names.end()) << name;
  }
}

TEST(Spec, PaperPresetsAreTableOneExactly) {
  for (const char* name : {"paper-2d", "paper-3d"}) {
    SCOPED_TRACE(name);
    const SimSpec s = spec_from_preset(name);
    EXPECT_EQ(s.particles.diameter, 1.0e-3);
    EXPECT_EQ(s.material.particle.density, 2500.0);
    EXPECT_EQ(s.material.particle.poisson, 0.2);
    EXPECT_EQ(s.material.friction, 0.5);
    EXPECT_EQ(s.material.restitution, 0.8);
    EXPECT_EQ(s.material.shear_modulus, 3.0e10);
    EXPECT_EQ(s.material.particle.youngs_modulus, 7.2e10);
    EXPECT_EQ(s.run.dt, 5.0e-7);
    // walls default to the grains' material
    EXPECT_EQ(s.material.wall.youngs_modulus, 7.2e10);
    EXPECT_EQ(s.material.wall_friction, 0.5);
  }
  const SimSpec s3 = spec_from_preset("paper-3d");
  EXPECT_EQ(s3.geometry.dim, 3);
  EXPECT_EQ(s3.geometry.silo_radius_d, 60.0);
  EXPECT_EQ(s3.particles.count, 4400000);
  const SimSpec s2 = spec_from_preset("paper-2d");
  EXPECT_EQ(s2.geometry.dim, 2);
  EXPECT_EQ(s2.geometry.silo_radius_d, 100.0);
  EXPECT_EQ(s2.particles.count, 200000);
}

TEST(Spec, UnknownKeyIsRefusedNamingIt) {
  SimSpec s;
  const auto e = error_of([&] { apply_toml(s, "[geometry]\napperture_radius_d = 3\n", "t.toml"); });
  EXPECT_NE(e.find("geometry.apperture_radius_d"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  const auto e2 = error_of([&] { apply_override(s, "run.dtt=1e-6"); });
  EXPECT_NE(e2.find("run.dtt"), std::string::npos) << e2;
}

TEST(Spec, WrongTypeIsRefusedNamingTheKey) {
  SimSpec s;
  auto e = error_of([&] { apply_toml(s, "[particles]\ncount = \"many\"\n", "t.toml"); });
  EXPECT_NE(e.find("particles.count"), std::string::npos) << e;
  EXPECT_NE(e.find("integer"), std::string::npos) << e;
  e = error_of([&] { apply_override(s, "particles.count=2.5"); });
  EXPECT_NE(e.find("particles.count"), std::string::npos) << e;
  e = error_of([&] { apply_override(s, "run.reinsert=maybe"); });
  EXPECT_NE(e.find("run.reinsert"), std::string::npos) << e;
  e = error_of([&] { apply_toml(s, "[run\n", "broken.toml"); });
  EXPECT_NE(e.find("broken.toml"), std::string::npos) << e;
}

TEST(Spec, OverridesParseAsToml) {
  SimSpec s;
  apply_override(s, "geometry.kind=floor");  // bare word taken as a string
  EXPECT_EQ(s.geometry.kind, GeometryKind::floor);
  apply_override(s, "geometry.aperture_radius_d=5");  // integer accepted for a float
  EXPECT_EQ(s.geometry.aperture_radius_d, 5.0);
  apply_override(s, "material.friction=0.3");
  EXPECT_EQ(s.material.friction, 0.3);
  EXPECT_EQ(s.material.wall_friction, 0.3);  // walls follow the grains unless set
  apply_override(s, "wall.friction=0.1");
  EXPECT_EQ(s.material.wall_friction, 0.1);
  EXPECT_EQ(s.material.friction, 0.3);
}

// contact.law selects a row of the law table; an unknown name lists the known ones.
TEST(Spec, ContactLawNamesARowOfTheLawTable) {
  SimSpec s;
  EXPECT_EQ(s.contact.law, "hertz_mindlin");
  for (const auto& m : contact::law_models()) {
    apply_override(s, "contact.law=" + std::string(m.name));
    EXPECT_NO_THROW(validate(s)) << m.name;
  }
  apply_override(s, "contact.law=hooke");
  EXPECT_EQ(error_of([&] { validate(s); }),
            "contact.law = \"hooke\": unknown law (known: hertz_mindlin, hertz_mindlin_rolling)");
}

// Rolling friction needs the law that has a rolling torque; the wall's follows the grains'.
TEST(Spec, RollingFrictionNeedsTheRollingLaw) {
  SimSpec s;
  apply_override(s, "material.rolling_friction=0.1");
  EXPECT_EQ(s.material.wall_rolling_friction, 0.1);
  const auto e = error_of([&] { validate(s); });
  EXPECT_EQ(e.rfind("contact.law = \"hertz_mindlin\": must be \"hertz_mindlin_rolling\"", 0), 0u) << e;
  apply_override(s, "contact.law=\"hertz_mindlin_rolling\"");
  EXPECT_NO_THROW(validate(s));
  apply_override(s, "wall.rolling_friction=-1");
  EXPECT_EQ(error_of([&] { validate(s); }).rfind("wall.rolling_friction = -1.0: must be >= 0", 0), 0u);
}

struct BadValue {
  const char* assignment;
  const char* key;
};

class SpecRefuses : public ::testing::TestWithParam<BadValue> {};

TEST_P(SpecRefuses, UnphysicalValueWithOneLineErrorNamingTheKey) {
  SimSpec s;
  apply_override(s, GetParam().assignment);
  const auto e = error_of([&] { validate(s); });
  ASSERT_FALSE(e.empty()) << GetParam().assignment << " was accepted";
  EXPECT_EQ(e.rfind(GetParam().key, 0), 0u) << e;  // starts with the key
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
}

INSTANTIATE_TEST_SUITE_P(Cases, SpecRefuses,
                         ::testing::Values(BadValue{"particles.diameter=-1e-3", "particles.diameter"},
                                           BadValue{"particles.diameter=0", "particles.diameter"},
                                           BadValue{"material.restitution=1.3", "material.restitution"},
                                           BadValue{"material.restitution=0", "material.restitution"},
                                           BadValue{"wall.restitution=-0.5", "wall.restitution"},
                                           BadValue{"geometry.aperture_radius_d=12", "geometry.aperture_radius_d"},
                                           BadValue{"geometry.dim=4", "geometry.dim"},
                                           BadValue{"material.poisson=0.7", "material.poisson"},
                                           BadValue{"material.youngs_modulus=-5", "material.youngs_modulus"},
                                           BadValue{"material.friction=-0.1", "material.friction"},
                                           BadValue{"material.rolling_friction=-0.1", "material.rolling_friction"},
                                           BadValue{"material.shear_modulus=1e10", "material.shear_modulus"},
                                           BadValue{"material.damping=\"viscous\"", "material.damping"},
                                           BadValue{"contact.law=\"hooke\"", "contact.law"},
                                           BadValue{"particles.polydispersity=0.6", "particles.polydispersity"},
                                           BadValue{"run.dt=-1e-7", "run.dt"}, BadValue{"run.skin_d=0", "run.skin_d"},
                                           BadValue{"particles.count=-3", "particles.count"}),
                         [](const ::testing::TestParamInfo<BadValue>& i) {
                           std::string n = std::to_string(i.index) + "_" + i.param.key;
                           for (char& c : n)
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           return n;
                         });

// Each phase's step count fits (a time over dt beyond int64 was taken as 0 steps: the run
// ran nothing and exited 0), and g and the silo's width have physical bounds: each refused
// naming the key that gives the value and the range.
TEST(Spec, StepCountsBeyondTheBoundAndUnphysicalGravityOrWidthAreRefusedNamingTheKey) {
  const std::string derived =
      "the time step derived from particles.diameter, material.density and material.youngs_modulus = ";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"run.dt=1e-300", "run.dt = 1e-300: must be at least 1e-15 s"},
      {"particles.diameter=1e-320", derived},
      {"material.density=1e-300", derived},
      {"material.youngs_modulus=1e300", derived},
      {"run.discharge_time=1e300", "run.discharge_time = 1e+300: must be at most 1e12 time steps, "},
      {"run.settle_time=1e300", "run.settle_time = 1e+300: must be at most 1e12 time steps, "},
      {"stream.snapshot_interval=1e300", "stream.snapshot_interval = 1e+300: must be at most 1e12 time steps, "},
      {"run.gravity=1e308", "run.gravity = 1e+308: must be in [0, 1e5] m/s^2"},
      {"geometry.silo_radius_d=1e300", "geometry.silo_radius_d = 1e+300: must be in (1, 1e5] (in diameters)"},
  };
  for (const auto& [assignment, message] : cases) {
    SimSpec s;
    apply_override(s, assignment);
    const auto e = error_of([&] { validate(s); });
    EXPECT_EQ(e.rfind(message, 0), 0u) << assignment << ": " << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
  SimSpec fine;
  apply_override(fine, "run.discharge_time=100");
  apply_override(fine, "run.gravity=98.1");
  EXPECT_EQ(error_of([&] { validate(fine); }), "");
}

TEST(Spec, RayleighTimeStepOfThePaperMaterial) {
  // t_R = pi r sqrt(rho/G) / (0.1631 nu + 0.8766), r = 0.5 mm, G = 3e10 Pa
  const SimSpec s = spec_from_preset("paper-3d");
  const double expect = M_PI * 0.5e-3 * std::sqrt(2500.0 / 3.0e10) / (0.1631 * 0.2 + 0.8766);
  EXPECT_NEAR(rayleigh_time(s), expect, 1e-12 * expect);
  EXPECT_NEAR(safe_time_step(s), 0.2 * expect, 1e-12 * expect);
  // the paper's own step is larger than the safe one: the driver warns about it
  EXPECT_GT(s.run.dt, safe_time_step(s));
  SimSpec auto_dt = s;
  auto_dt.run.dt = 0.0;
  EXPECT_EQ(time_step(auto_dt), safe_time_step(s));
}

TEST(Spec, ToTomlRoundTrips) {
  SimSpec s = spec_from_preset("quick-3d");
  apply_override(s, "io.state_file=out.csv");
  SimSpec t;
  apply_toml(t, to_toml(s), "round-trip");
  EXPECT_EQ(to_toml(t), to_toml(s));
}

// Every float key, from a file or --set, refuses inf, -inf and nan (TOML spells them
// so) and 1e999, naming the key: no "> 0" range check may let an
// infinity through (an infinite density or silo ran with exit status 0).
TEST(Spec, EveryFloatKeyRefusesNonFiniteValuesNamingTheKey) {
  int floats = 0;
  for (const auto& key : config_keys()) {
    if (key.type != "float") continue;
    const std::string& k = key.name;
    ++floats;
    for (const char* bad : {"inf", "-inf", "nan", "1e999"}) {
      SimSpec s;
      const auto e = error_of([&] { apply_override(s, k + "=" + bad); });
      EXPECT_EQ(e.rfind(k + " = ", 0), 0u) << k << "=" << bad << ": " << e;
      if (std::string(bad) != "1e999") {  // (TOML refuses that literal itself: "expected a float")
        EXPECT_NE(e.find("must be a finite number"), std::string::npos) << k << "=" << bad << ": " << e;
      }
    }
  }
  EXPECT_GT(floats, 20) << "the float keys were not found";
}

// Resources are checked against the machine before any work: a grain count beyond its
// memory (an OOM kill that endangers other jobs) and a thread count far beyond its cores
// (libgomp crashed) are refused naming the key and the limit.
TEST(Spec, GrainAndThreadCountsBeyondTheMachineAreRefused) {
  SimSpec s = spec_from_preset("quick-2d");
  s.particles.count = max_grains() + 1;
  auto e = error_of([&] { validate(s); });
  EXPECT_NE(e.find("particles.count = " + std::to_string(max_grains() + 1)), std::string::npos) << e;
  EXPECT_NE(e.find("memory"), std::string::npos) << e;
  s.particles.count = 1000;
  EXPECT_NO_THROW(validate(s));
  s.run.threads = max_threads() + 1;
  e = error_of([&] { validate(s); });
  EXPECT_NE(e.find("run.threads = " + std::to_string(max_threads() + 1)), std::string::npos) << e;
  EXPECT_NE(e.find("cores"), std::string::npos) << e;
  s.run.threads = max_threads();
  EXPECT_NO_THROW(validate(s));
  EXPECT_GE(max_threads(), 4);
  EXPECT_GT(max_grains(), 100000) << "a machine that can run this test holds 1e5 grains";
}

// A time step the integration cannot survive is refused, not warned: above twice the
// Rayleigh time (the paper's own step is one) unless run.force_dt says so.
TEST(Spec, TimeStepBeyondTwiceTheRayleighTimeIsRefusedUnlessForced) {
  SimSpec s = spec_from_preset("quick-2d");
  const double tr = rayleigh_time(s);
  s.run.dt = 1.9 * tr;
  EXPECT_NO_THROW(validate(s));
  s.run.dt = 2.1 * tr;
  const auto e = error_of([&] { validate(s); });
  EXPECT_EQ(e.rfind("run.dt = ", 0), 0u) << e;
  EXPECT_NE(e.find("run.force_dt = true"), std::string::npos) << e;
  apply_override(s, "run.force_dt=true");
  EXPECT_NO_THROW(validate(s));
  // the paper's step at the paper's stiffness passes
  EXPECT_NO_THROW(validate(spec_from_preset("paper-3d")));
}

// An endpoint given is streaming asked for (stream.required): a run that cannot stream
// stops. A bare sim (the built-in endpoint) runs unstreamed as before; an explicit
// stream.required, in the same file or set after the endpoint, wins.
TEST(Spec, GivingAnEndpointMakesTheStreamRequired) {
  SimSpec bare;
  EXPECT_FALSE(bare.stream.required);
  SimSpec set;
  apply_override(set, "stream.endpoint=ipc:///tmp/x");
  EXPECT_TRUE(set.stream.required);
  apply_override(set, "stream.required=false");
  EXPECT_FALSE(set.stream.required);
  SimSpec file;
  apply_toml(file, "[stream]\nendpoint = \"ipc:///tmp/x\"\n", "t.toml");
  EXPECT_TRUE(file.stream.required);
  SimSpec off;
  apply_toml(off, "[stream]\nendpoint = \"ipc:///tmp/x\"\nrequired = false\n", "t.toml");
  EXPECT_FALSE(off.stream.required);
  SimSpec other;
  apply_toml(other, "[stream]\nwindow = 4\n", "t.toml");
  EXPECT_FALSE(other.stream.required);
}
