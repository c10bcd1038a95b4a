#include "siloflow/sim/spec.hpp"

#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <type_traits>

#include "siloflow/common/key_table.hpp"
#include "siloflow/proto/messages.hpp"
#include "siloflow/sim/contact/damping.hpp"
#include "siloflow/sim/contact/laws.hpp"
#include "siloflow_presets.hpp"  // generated: kPresets {name, text}

namespace siloflow::sim {
namespace {

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

std::string fmt(double v) {
  std::ostringstream o;
  o.precision(12);
  o << v;
  std::string s = o.str();
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string kind_name(GeometryKind k) {
  switch (k) {
    case GeometryKind::silo: return "silo";
    case GeometryKind::floor: return "floor";
    case GeometryKind::none: return "none";
  }
  return "?";
}

using common::config_key;
using SimKey = common::ConfigKey<SimSpec>;
constexpr std::string_view kLister = "siloflow sim --list-keys";

template <class Get> SimKey key(const char* name, const char* unit, const char* doc, Get get) {
  return config_key<SimSpec>(name, unit, doc, get);
}

const std::vector<SimKey>& key_rows() {
  // one key per line: a table
  // clang-format off
  static const std::vector<SimKey> keys{
      SimKey{"geometry.kind", "string", "-", "silo (flat bottom with aperture, walls), floor (plane z = 0), none (free space)",
                [](const SimSpec& s) { return "\"" + kind_name(s.geometry.kind) + "\""; },
                [](SimSpec& s, const toml::node& n, const std::string& k) {
                  const auto v = common::key_detail::as_string(n, k);
                  if (v == "silo") s.geometry.kind = GeometryKind::silo;
                  else if (v == "floor") s.geometry.kind = GeometryKind::floor;
                  else if (v == "none") s.geometry.kind = GeometryKind::none;
                  else fail("geometry.kind = \"" + v + "\": must be one of silo, floor, none");
                }},
      key("geometry.dim", "-", "3, or 2 for quasi-2D (centres in y = 0, rotation about y only)", [](SimSpec& s) -> auto& { return s.geometry.dim; }),
      key("geometry.silo_radius_d", "d", "H: cylinder radius (3D) or half-width, walls at x = +-H (2D)", [](SimSpec& s) -> auto& { return s.geometry.silo_radius_d; }),
      key("geometry.aperture_radius_d", "d", "R: radius of the hole (3D) or half-width of the slot |x| < R (2D)", [](SimSpec& s) -> auto& { return s.geometry.aperture_radius_d; }),
      key("particles.count", "-", "number of grains to fill (ignored with io.init_file / io.restart_file)", [](SimSpec& s) -> auto& { return s.particles.count; }),
      key("particles.diameter", "m", "d: mean grain diameter", [](SimSpec& s) -> auto& { return s.particles.diameter; }),
      key("particles.polydispersity", "-", "p: diameters uniform in d (1 - p, 1 + p), 0 <= p < 0.5", [](SimSpec& s) -> auto& { return s.particles.polydispersity; }),
      key("material.youngs_modulus", "Pa", "E of the grains", [](SimSpec& s) -> auto& { return s.material.particle.youngs_modulus; }),
      key("material.poisson", "-", "Poisson ratio of the grains", [](SimSpec& s) -> auto& { return s.material.particle.poisson; }),
      key("material.shear_modulus", "Pa", "G of the grains: 0 = E/(2(1+nu)); otherwise checked against it", [](SimSpec& s) -> auto& { return s.material.shear_modulus; }),
      key("material.density", "kg/m^3", "grain density rho", [](SimSpec& s) -> auto& { return s.material.particle.density; }),
      key("material.restitution", "-", "particle-particle restitution e in (0, 1]", [](SimSpec& s) -> auto& { return s.material.restitution; }),
      key("material.friction", "-", "particle-particle Coulomb friction mu >= 0", [](SimSpec& s) -> auto& { return s.material.friction; }),
      key("material.damping", "-", "damping sub-model: restitution (measured e = configured e) or liggghts", [](SimSpec& s) -> auto& { return s.material.damping; }),
      key("material.rolling_friction", "-", "particle-particle rolling friction mu_r >= 0: a torque mu_r R* |F_n| against rolling (needs contact.law = hertz_mindlin_rolling)", [](SimSpec& s) -> auto& { return s.material.rolling_friction; }),
      key("contact.law", "-", "contact law: hertz_mindlin (Hertz-Mindlin with tangential history and Coulomb friction) or hertz_mindlin_rolling (the same plus rolling friction)", [](SimSpec& s) -> auto& { return s.contact.law; }),
      key("wall.youngs_modulus", "Pa", "E of the walls (default: the grains')", [](SimSpec& s) -> auto& { return s.material.wall.youngs_modulus; }),
      key("wall.poisson", "-", "Poisson ratio of the walls (default: the grains')", [](SimSpec& s) -> auto& { return s.material.wall.poisson; }),
      key("wall.restitution", "-", "particle-wall restitution in (0, 1] (default: the grains')", [](SimSpec& s) -> auto& { return s.material.wall_restitution; }),
      key("wall.friction", "-", "particle-wall friction >= 0 (default: the grains')", [](SimSpec& s) -> auto& { return s.material.wall_friction; }),
      key("wall.rolling_friction", "-", "particle-wall rolling friction mu_r >= 0 (default: the grains')", [](SimSpec& s) -> auto& { return s.material.wall_rolling_friction; }),
      key("run.dt", "s", "time step; 0 = the safe step derived from the material", [](SimSpec& s) -> auto& { return s.run.dt; }),
      key("run.force_dt", "-", "accept a run.dt above twice the Rayleigh time of the material (refused otherwise: too few steps per collision to be stable)", [](SimSpec& s) -> auto& { return s.run.force_dt; }),
      key("run.gravity", "m/s^2", "g, along -z", [](SimSpec& s) -> auto& { return s.run.gravity; }),
      key("run.settle_time", "s", "longest settling after the fill, aperture closed", [](SimSpec& s) -> auto& { return s.run.settle_time; }),
      key("run.settle_speed", "m/s", "settling ends when the largest grain speed is below this", [](SimSpec& s) -> auto& { return s.run.settle_speed; }),
      key("run.discharge_time", "s", "simulated time with the aperture open", [](SimSpec& s) -> auto& { return s.run.discharge_time; }),
      key("run.open_aperture", "-", "open the aperture after settling (false: closed box)", [](SimSpec& s) -> auto& { return s.run.open_aperture; }),
      key("run.reinsert", "-", "re-insert grains that left through the aperture at the top of the packing", [](SimSpec& s) -> auto& { return s.run.reinsert; }),
      key("run.exit_depth_d", "d", "a grain below z = -exit_depth_d d has left the silo", [](SimSpec& s) -> auto& { return s.run.exit_depth_d; }),
      key("run.seed", "-", "random seed (fill, polydispersity, re-insertion)", [](SimSpec& s) -> auto& { return s.run.seed; }),
      key("run.threads", "-", "OpenMP threads; 0 = all cores", [](SimSpec& s) -> auto& { return s.run.threads; }),
      key("run.skin_d", "d", "Verlet-list skin; the list is rebuilt when a grain moved skin/2", [](SimSpec& s) -> auto& { return s.run.skin_d; }),
      key("run.sort_every", "builds", "re-order the grains along a Morton curve every this many list builds (speed only; 0 = never)", [](SimSpec& s) -> auto& { return s.run.sort_every; }),
      key("run.simd", "-", "the Hertz-Mindlin law between grains in SIMD lanes, the widest the processor has (speed only; false: the scalar loop, whose results are the same bit for bit)", [](SimSpec& s) -> auto& { return s.run.simd; }),
      key("run.prefetch_from", "grains", "the pair loop prefetches the lines of the rows ahead from this many grains on (speed only: where the arrays outgrow the caches; 0 = always)", [](SimSpec& s) -> auto& { return s.run.prefetch_from; }),
      key("io.init_file", "-", "initial state, CSV or HDF5 (x y z vx vy vz wx wy wz d); skips fill and settle", [](SimSpec& s) -> auto& { return s.io.init_file; }),
      key("io.init_max_overlap", "-", "refuse an io.init_file whose grains overlap a wall or each other by more than this fraction of a diameter (checked before any step)", [](SimSpec& s) -> auto& { return s.io.init_max_overlap; }),
      key("io.progress_file", "-", "also write the progress (phase, simulated time, ETA) as JSON to this file, replaced atomically at each progress line and at the end (study views read it)", [](SimSpec& s) -> auto& { return s.io.progress_file; }),
      key("io.restart_file", "-", "HDF5 checkpoint to continue from (bit-identical continuation)", [](SimSpec& s) -> auto& { return s.io.restart_file; }),
      key("io.state_file", "-", "state written at the end, .csv or .h5 (same columns as io.init_file)", [](SimSpec& s) -> auto& { return s.io.state_file; }),
      key("io.state_every", "steps", "also write the state every this many steps (0 = only at the end)", [](SimSpec& s) -> auto& { return s.io.state_every; }),
      key("io.checkpoint_file", "-", "HDF5 checkpoint (with contact history), written at the end", [](SimSpec& s) -> auto& { return s.io.checkpoint_file; }),
      key("io.checkpoint_every", "steps", "also checkpoint every this many steps (0 = only at the end)", [](SimSpec& s) -> auto& { return s.io.checkpoint_every; }),
      key("io.vtk_dir", "-", "directory for VTK particle files (ParaView); empty = none", [](SimSpec& s) -> auto& { return s.io.vtk_dir; }),
      key("io.vtk_every", "steps", "VTK output interval", [](SimSpec& s) -> auto& { return s.io.vtk_every; }),
      key("io.progress_seconds", "s", "wall-clock seconds between progress lines; 0 = quiet", [](SimSpec& s) -> auto& { return s.io.progress_seconds; }),
      key("stream.enabled", "-", "stream snapshots to a collector (false: run as a stand-alone sim)", [](SimSpec& s) -> auto& { return s.stream.enabled; }),
      key("stream.endpoint", "-", "the collector's ingest endpoint (lossless: the sim waits for a slow collector)", [](SimSpec& s) -> auto& { return s.stream.endpoint; }),
      key("stream.server_key", "-", "the collector's CURVE public key (file or Z85 text), for an endpoint beyond this machine", [](SimSpec& s) -> auto& { return s.stream.server_key; }),
      key("stream.client_key", "-", "this sim's CURVE key pair file (siloflow keygen), for a collector that admits listed clients only", [](SimSpec& s) -> auto& { return s.stream.client_key; }),
      key("stream.monitor_endpoint", "-", "bind a lossy publisher here for monitors (drops when they fall behind); empty = none", [](SimSpec& s) -> auto& { return s.stream.monitor_endpoint; }),
      key("stream.snapshot_every", "steps", "steps between snapshots; 0 = from stream.snapshot_interval", [](SimSpec& s) -> auto& { return s.stream.snapshot_every; }),
      key("stream.snapshot_interval", "s", "simulated time between snapshots; 0 = the paper's (0.05 s in 3D, 0.01 s in 2D)", [](SimSpec& s) -> auto& { return s.stream.snapshot_interval; }),
      key("stream.run_id", "-", "the run's id in the collector; empty = made from dim, R, seed, date and process id", [](SimSpec& s) -> auto& { return s.stream.run_id; }),
      key("stream.window", "-", "unacknowledged snapshots in flight before the sim waits for the collector", [](SimSpec& s) -> auto& { return s.stream.window; }),
      key("stream.connect_timeout", "s", "wait this long for a collector at the start, then stop streaming (see stream.required)", [](SimSpec& s) -> auto& { return s.stream.connect_timeout; }),
      key("stream.wait_limit", "s", "wait this long for a collector that went away, then stop streaming", [](SimSpec& s) -> auto& { return s.stream.wait_limit; }),
      key("stream.required", "-", "when the stream stops (no collector within connect_timeout, refused, gone past wait_limit) the run stops too, writes its checkpoint and exits with status 3; false: it runs on unstreamed. Giving stream.endpoint sets it true (set it after the endpoint to change that)", [](SimSpec& s) -> auto& { return s.stream.required; }),
      key("stream.heartbeat_seconds", "s", "wall-clock seconds between heartbeats to the collector; 0 = none", [](SimSpec& s) -> auto& { return s.stream.heartbeat_seconds; }),
  };
  // clang-format on
  return keys;
}

}  // namespace

const std::vector<common::ConfigKey<SimSpec>>& config_keys() { return key_rows(); }

void apply_toml(SimSpec& spec, std::string_view text, std::string_view origin) {
  const toml::table t = common::parse_toml(text, origin);
  // material values given without wall values carry over to the walls
  const auto* mat = t["material"].as_table();
  const auto* wall = t["wall"].as_table();
  common::apply_table(key_rows(), spec, t, origin, kLister);
  if (mat && !(wall && wall->contains("youngs_modulus")) && mat->contains("youngs_modulus"))
    spec.material.wall.youngs_modulus = spec.material.particle.youngs_modulus;
  if (mat && !(wall && wall->contains("poisson")) && mat->contains("poisson"))
    spec.material.wall.poisson = spec.material.particle.poisson;
  if (mat && !(wall && wall->contains("restitution")) && mat->contains("restitution"))
    spec.material.wall_restitution = spec.material.restitution;
  if (mat && !(wall && wall->contains("friction")) && mat->contains("friction"))
    spec.material.wall_friction = spec.material.friction;
  if (mat && !(wall && wall->contains("rolling_friction")) && mat->contains("rolling_friction"))
    spec.material.wall_rolling_friction = spec.material.rolling_friction;
  // an endpoint given is streaming asked for: a run that cannot stream stops
  const auto* stream = t["stream"].as_table();
  if (stream && stream->contains("endpoint") && !stream->contains("required")) spec.stream.required = true;
}

void apply_override(SimSpec& spec, std::string_view assignment) {
  common::apply_override(key_rows(), spec, assignment, kLister);
  const std::string key(assignment.substr(0, assignment.find_first_of("= ")));
  // overriding a grain property does not silently leave the walls behind
  if (key == "material.youngs_modulus") spec.material.wall.youngs_modulus = spec.material.particle.youngs_modulus;
  if (key == "material.poisson") spec.material.wall.poisson = spec.material.particle.poisson;
  if (key == "material.restitution") spec.material.wall_restitution = spec.material.restitution;
  if (key == "material.friction") spec.material.wall_friction = spec.material.friction;
  if (key == "material.rolling_friction") spec.material.wall_rolling_friction = spec.material.rolling_friction;
  if (key == "stream.endpoint") spec.stream.required = true;
}

void validate(const SimSpec& s) {
  auto need = [](bool ok, const std::string& key, const std::string& value, const std::string& rule) {
    if (!ok) fail(key + " = " + value + ": " + rule);
  };
  const auto& g = s.geometry;
  need(g.dim == 2 || g.dim == 3, "geometry.dim", std::to_string(g.dim), "must be 2 or 3");
  if (g.kind == GeometryKind::silo) {
    need(g.silo_radius_d > 1.0 && g.silo_radius_d <= kMaxSiloRadiusD, "geometry.silo_radius_d", fmt(g.silo_radius_d),
         "must be in (1, 1e5] (in diameters)");
    need(g.aperture_radius_d > 0.5, "geometry.aperture_radius_d", fmt(g.aperture_radius_d),
         "must be > 0.5 (R_r = R - d/2 > 0)");
    need(g.aperture_radius_d < g.silo_radius_d, "geometry.aperture_radius_d", fmt(g.aperture_radius_d),
         "must be smaller than geometry.silo_radius_d = " + fmt(g.silo_radius_d) + " (aperture wider than the silo)");
  }
  const auto& p = s.particles;
  const bool given_grains = !s.io.init_file.empty() || !s.io.restart_file.empty();
  need(p.count >= 1 || (given_grains && p.count == 0), "particles.count", std::to_string(p.count),
       "must be >= 1 (0 only with io.init_file or io.restart_file, which give the grains)");
  need(s.io.init_file.empty() || s.io.restart_file.empty(), "io.init_file", "\"" + s.io.init_file + "\"",
       "cannot be given with io.restart_file (the checkpoint holds the grains; give one of them)");
  need(p.diameter > 0.0 && std::isfinite(p.diameter), "particles.diameter", fmt(p.diameter), "must be > 0");
  need(p.polydispersity >= 0.0 && p.polydispersity < 0.5, "particles.polydispersity", fmt(p.polydispersity),
       "must be in [0, 0.5)");
  auto check_material = [&](const contact::Material& m, const std::string& pre) {
    need(m.youngs_modulus > 0.0 && std::isfinite(m.youngs_modulus), pre + ".youngs_modulus", fmt(m.youngs_modulus),
         "must be > 0");
    need(m.poisson > -1.0 && m.poisson <= 0.5, pre + ".poisson", fmt(m.poisson), "must be in (-1, 0.5]");
  };
  check_material(s.material.particle, "material");
  check_material(s.material.wall, "wall");
  need(s.material.particle.density > 0.0, "material.density", fmt(s.material.particle.density), "must be > 0");
  if (s.material.shear_modulus != 0.0) {
    const double G = s.material.particle.youngs_modulus / (2.0 * (1.0 + s.material.particle.poisson));
    need(std::fabs(s.material.shear_modulus - G) <= 0.01 * G, "material.shear_modulus", fmt(s.material.shear_modulus),
         "must equal E/(2(1+nu)) = " + fmt(G) + " within 1% (or 0 to derive it)");
  }
  need(s.material.restitution > 0.0 && s.material.restitution <= 1.0, "material.restitution",
       fmt(s.material.restitution), "must be in (0, 1]");
  need(s.material.wall_restitution > 0.0 && s.material.wall_restitution <= 1.0, "wall.restitution",
       fmt(s.material.wall_restitution), "must be in (0, 1]");
  need(s.material.friction >= 0.0, "material.friction", fmt(s.material.friction), "must be >= 0");
  need(s.material.wall_friction >= 0.0, "wall.friction", fmt(s.material.wall_friction), "must be >= 0");
  contact::find_damping_model(s.material.damping);
  contact::find_law_model(s.contact.law);
  need(s.material.rolling_friction >= 0.0 && std::isfinite(s.material.rolling_friction), "material.rolling_friction",
       fmt(s.material.rolling_friction), "must be >= 0");
  need(s.material.wall_rolling_friction >= 0.0 && std::isfinite(s.material.wall_rolling_friction),
       "wall.rolling_friction", fmt(s.material.wall_rolling_friction), "must be >= 0");
  const bool rolls = s.material.rolling_friction > 0.0 || s.material.wall_rolling_friction > 0.0;
  need(!rolls || s.contact.law == "hertz_mindlin_rolling", "contact.law", "\"" + s.contact.law + "\"",
       "must be \"hertz_mindlin_rolling\" when material.rolling_friction or wall.rolling_friction is > 0 (the other "
       "laws have no rolling torque)");
  const auto& r = s.run;
  need(r.dt >= 0.0 && std::isfinite(r.dt), "run.dt", fmt(r.dt), "must be >= 0 (0 = derived)");
  need(r.gravity >= 0.0 && r.gravity <= kMaxGravity, "run.gravity", fmt(r.gravity),
       "must be in [0, 1e5] m/s^2 (10^4 g: a centrifuge's)");
  need(r.settle_time >= 0.0, "run.settle_time", fmt(r.settle_time), "must be >= 0");
  need(r.settle_speed > 0.0, "run.settle_speed", fmt(r.settle_speed), "must be > 0");
  need(r.discharge_time >= 0.0, "run.discharge_time", fmt(r.discharge_time), "must be >= 0");
  need(r.exit_depth_d > 0.5, "run.exit_depth_d", fmt(r.exit_depth_d), "must be > 0.5");
  need(r.threads >= 0, "run.threads", std::to_string(r.threads), "must be >= 0 (0 = all cores)");
  need(r.threads <= max_threads(), "run.threads", std::to_string(r.threads),
       "must be at most " + std::to_string(max_threads()) + " on this machine (4 x its " +
           std::to_string(std::max(1u, std::thread::hardware_concurrency())) + " cores)");
  need(p.count <= max_grains(), "particles.count", std::to_string(p.count),
       "must be at most " + std::to_string(max_grains()) + " on this machine (its memory at ~1 kB per grain)");
  need(r.skin_d > 0.0 && r.skin_d <= 2.0, "run.skin_d", fmt(r.skin_d), "must be in (0, 2]");
  need(r.sort_every >= 0 && r.sort_every <= 1000000, "run.sort_every", std::to_string(r.sort_every),
       "must be in [0, 1000000] (0 = never)");
  need(r.prefetch_from >= 0, "run.prefetch_from", std::to_string(r.prefetch_from), "must be >= 0 (0 = always)");
  need(s.io.state_every >= 0, "io.state_every", std::to_string(s.io.state_every), "must be >= 0");
  need(s.io.init_max_overlap >= 0.0 && s.io.init_max_overlap <= 1.0, "io.init_max_overlap", fmt(s.io.init_max_overlap),
       "must be in [0, 1] (a fraction of a diameter)");
  need(s.io.checkpoint_every >= 0, "io.checkpoint_every", std::to_string(s.io.checkpoint_every), "must be >= 0");
  need(s.io.vtk_every >= 0, "io.vtk_every", std::to_string(s.io.vtk_every), "must be >= 0");
  need(s.io.vtk_dir.empty() || s.io.vtk_every > 0, "io.vtk_every", std::to_string(s.io.vtk_every),
       "must be > 0 when io.vtk_dir is set");
  need(s.io.progress_seconds >= 0.0, "io.progress_seconds", fmt(s.io.progress_seconds), "must be >= 0");
  const auto& st = s.stream;
  need(!st.enabled || !st.endpoint.empty(), "stream.endpoint", "\"\"", "must be set when stream.enabled = true");
  need(st.snapshot_every >= 0, "stream.snapshot_every", std::to_string(st.snapshot_every), "must be >= 0");
  need(st.snapshot_interval >= 0.0 && std::isfinite(st.snapshot_interval), "stream.snapshot_interval",
       fmt(st.snapshot_interval), "must be >= 0 (0 = the paper's)");
  need(st.run_id.empty() || proto::valid_run_id(st.run_id), "stream.run_id", "\"" + st.run_id + "\"",
       "must be at most 128 printable characters without spaces");
  need(st.window >= 1 && st.window <= 1024, "stream.window", std::to_string(st.window), "must be in [1, 1024]");
  need(st.connect_timeout > 0.0, "stream.connect_timeout", fmt(st.connect_timeout), "must be > 0");
  need(st.wait_limit > 0.0, "stream.wait_limit", fmt(st.wait_limit), "must be > 0");
  need(st.heartbeat_seconds >= 0.0, "stream.heartbeat_seconds", fmt(st.heartbeat_seconds), "must be >= 0");
  // last: the Rayleigh time needs the material checked above. The limit is twice it: the
  // paper's own step is one Rayleigh time (5e-7 s at 7.2e10 Pa), and at two a Hertz
  // collision at 1 m/s lasts only ~3 steps, near where velocity Verlet stops being stable
  need(r.dt <= 2.0 * rayleigh_time(s) || r.force_dt, "run.dt", fmt(r.dt),
       "must be at most twice the Rayleigh time of this material, " + fmt(2.0 * rayleigh_time(s)) +
           " s (a collision would take too few steps to be stable; the safe step is " + fmt(safe_time_step(s)) +
           " s); set run.force_dt = true to run it anyway");
  // every step count fits (a time over dt beyond int64 gave 0 steps, run and exited 0 without a word):
  // dt of at least 1e-15 s (10 nm grains of the stiffest solid take ~1e-12 s), at most 1e12 steps a phase
  const double dt = time_step(s);
  const std::string dt_is = (r.dt > 0.0 ? "run.dt = " : "the derived dt = ") + fmt(dt) + " s";
  if (r.dt > 0.0)
    need(dt >= kMinTimeStep, "run.dt", fmt(dt), "must be at least 1e-15 s");
  else
    need(dt >= kMinTimeStep,
         "the time step derived from particles.diameter, material.density and material.youngs_modulus", fmt(dt),
         "must be at least 1e-15 s (a grain too small, too light or too stiff for any run)");
  const auto steps_fit = [&](double time, const std::string& key) {
    need(time / dt <= kMaxSteps, key, fmt(time),
         "must be at most 1e12 time steps, " + fmt(kMaxSteps * dt) + " s at " + dt_is);
  };
  steps_fit(r.settle_time, "run.settle_time");
  steps_fit(r.discharge_time, "run.discharge_time");
  steps_fit(st.snapshot_interval, "stream.snapshot_interval");
}

int max_threads() { return 4 * static_cast<int>(std::max(1u, std::thread::hardware_concurrency())); }

std::int64_t max_grains() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page <= 0) return std::numeric_limits<std::int64_t>::max();
  return static_cast<std::int64_t>(static_cast<double>(pages) * static_cast<double>(page) / kBytesPerGrain);
}

std::int64_t snapshot_steps(const SimSpec& s) {
  if (s.stream.snapshot_every > 0) return s.stream.snapshot_every;
  const double interval =
      s.stream.snapshot_interval > 0 ? s.stream.snapshot_interval : (s.geometry.dim == 2 ? 0.01 : 0.05);
  return std::max<std::int64_t>(1, std::llround(interval / time_step(s)));
}

std::vector<std::string> preset_names() {
  std::vector<std::string> names;
  for (const auto& p : kPresets) names.emplace_back(p.name);
  return names;
}

std::string preset_text(std::string_view name) {
  std::string known;
  for (const auto& p : kPresets) {
    if (p.name == name) return std::string(p.text);
    known += (known.empty() ? "" : ", ") + std::string(p.name);
  }
  fail("preset \"" + std::string(name) + "\": unknown (known: " + known + ")");
}

SimSpec spec_from_preset(std::string_view name) {
  SimSpec s;
  apply_toml(s, preset_text(name), "preset " + std::string(name));
  return s;
}

double rayleigh_time(const SimSpec& s) {
  const auto& m = s.material.particle;
  const double G = m.youngs_modulus / (2.0 * (1.0 + m.poisson));
  const double r_min = 0.5 * s.particles.diameter * (1.0 - s.particles.polydispersity);
  return std::numbers::pi * r_min * std::sqrt(m.density / G) / (0.1631 * m.poisson + 0.8766);
}

double safe_time_step(const SimSpec& s) { return 0.2 * rayleigh_time(s); }

double time_step(const SimSpec& s) { return s.run.dt > 0.0 ? s.run.dt : safe_time_step(s); }

std::string to_toml(const SimSpec& s) { return common::to_toml(key_rows(), s); }

}  // namespace siloflow::sim
