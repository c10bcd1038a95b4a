#pragma once
// SimSpec: the validated description of one DEM run. Built from TOML (a preset
// or a file) plus `--set key=value` overrides, checked once by validate(); the
// Simulation is built from it and never parses text. Every key, with its unit,
// default and meaning, is in config_keys() (printed by `siloflow sim --list-keys`
// and in docs/config.md).
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "siloflow/common/key_table.hpp"
#include "siloflow/sim/contact/material.hpp"

namespace siloflow::sim {

enum class GeometryKind { silo, floor, none };

struct GeometrySpec {
  GeometryKind kind = GeometryKind::silo;
  int dim = 3;                     // 2 (quasi-2D, centres in y = 0) or 3
  double silo_radius_d = 10.0;     // H / d: cylinder radius (3D) or half-width (2D)
  double aperture_radius_d = 3.0;  // R / d: hole radius (3D) or slot half-width (2D)
};

struct ParticleSpec {
  std::int64_t count = 2000;
  double diameter = 1e-3;       // d [m]: mean diameter
  double polydispersity = 0.0;  // diameters uniform in d (1 +- p)
};

struct MaterialSpec {
  contact::Material particle;           // E, nu, rho of the grains
  contact::Material wall;               // E, nu of the walls (rho unused)
  double shear_modulus = 0.0;           // G [Pa]: 0 = derived; else must equal E/(2(1+nu))
  double restitution = 0.8;             // particle-particle e
  double friction = 0.5;                // particle-particle mu
  double wall_restitution = 0.8;        // particle-wall e
  double wall_friction = 0.5;           // particle-wall mu
  double rolling_friction = 0.0;        // particle-particle mu_r (contact.law hertz_mindlin_rolling)
  double wall_rolling_friction = 0.0;   // particle-wall mu_r
  std::string damping = "restitution";  // damping sub-model (damping.hpp)
};

struct ContactSpec {
  std::string law = "hertz_mindlin";  // contact law (contact/laws.hpp)
};

struct RunSpec {
  double dt = 0.0;              // [s]; 0 = derived from the material (safe_time_step)
  bool force_dt = false;        // accept a dt above twice the Rayleigh time (validate refuses it otherwise)
  double gravity = 9.81;        // g [m/s^2], along -z
  double settle_time = 0.5;     // longest settling after the fill [s]
  double settle_speed = 0.02;   // settled when the largest speed is below this [m/s]
  double discharge_time = 0.5;  // simulated time with the aperture open [s]
  bool open_aperture = true;    // false: keep the aperture closed (a closed box)
  bool reinsert = true;         // re-insert particles that left through the aperture
  double exit_depth_d = 3.0;    // particles below z = -exit_depth_d d have left
  std::uint64_t seed = 1;
  int threads = 0;      // 0 = OpenMP default (all cores)
  double skin_d = 0.2;  // Verlet skin / d
  int sort_every = 10;  // list builds between re-orderings of the grains along a Morton curve; 0 = never
  bool simd = true;     // the Hertz-Mindlin pair law in SIMD lanes (contact_batch.hpp); the same results bit for bit
  std::int64_t prefetch_from = 50000;  // the pair loop prefetches rows ahead from this many grains on (prefetch.hpp)
};

struct IoSpec {
  std::string init_file;           // CSV or HDF5 initial state (skips the fill)
  double init_max_overlap = 0.05;  // refuse an init state whose grains overlap (walls, each other) by more [of d]
  std::string restart_file;        // HDF5 checkpoint to continue from
  std::string state_file;          // written at the end (and every state_every steps)
  std::int64_t state_every = 0;
  std::string checkpoint_file;  // HDF5 checkpoint written every checkpoint_every steps and at the end
  std::int64_t checkpoint_every = 0;
  std::string vtk_dir;  // VTK particle files, every vtk_every steps
  std::int64_t vtk_every = 0;
  double progress_seconds = 2.0;  // wall-clock seconds between progress lines; 0 = none
  std::string progress_file;      // the progress also as JSON here (phase, time, ETA), rewritten atomically
};

// Streaming snapshots to a collector (proto/stream_sink.hpp says how the two paths behave).
struct StreamSpec {
  bool enabled = true;                        // false: no streaming at all
  std::string endpoint = "private://ingest";  // the collector's ingest endpoint (lossless path)
  std::string server_key;                     // collector's CURVE public key (file or Z85) for a remote endpoint
  std::string client_key;                     // this sim's CURVE key pair file, for a collector with an allow-list
  std::string monitor_endpoint;               // bind a lossy PUB here for monitors; empty = none
  std::int64_t snapshot_every = 0;            // steps between snapshots; 0 = from snapshot_interval
  double snapshot_interval = 0.0;             // [s] between snapshots; 0 = the paper's: 0.05 s (3D), 0.01 s (2D)
  std::string run_id;                         // empty = made from dim, R, seed, date and pid
  std::int64_t window = 8;                    // unacknowledged snapshots before the sim waits for the collector
  double connect_timeout = 2.0;               // [s] to wait for a collector at the start
  double wait_limit = 600.0;                  // [s] to wait for a vanished collector before streaming stops
  // the stream stopped (no collector, refused, gone): the run stops, exit 3. Giving
  // stream.endpoint (file or --set) sets it true: streaming was asked for
  bool required = false;
  double heartbeat_seconds = 5.0;  // wall-clock seconds between heartbeats; 0 = none
};

struct SimSpec {
  GeometrySpec geometry;
  ParticleSpec particles;
  MaterialSpec material;
  ContactSpec contact;
  RunSpec run;
  IoSpec io;
  StreamSpec stream;

  double d() const { return particles.diameter; }
  double silo_radius() const { return geometry.silo_radius_d * particles.diameter; }
  double aperture_radius() const { return geometry.aperture_radius_d * particles.diameter; }
};

// The table of every key, in documentation order.
const std::vector<common::ConfigKey<SimSpec>>& config_keys();

// Applies a TOML document (text) on top of `spec`. Unknown keys and wrong types
// throw std::invalid_argument naming the key; `origin` names the source in errors.
void apply_toml(SimSpec& spec, std::string_view toml_text, std::string_view origin);
// Applies one `key=value` override (value in TOML syntax; bare words are strings).
void apply_override(SimSpec& spec, std::string_view assignment);
// Throws std::invalid_argument "key = value: must be ..." for unphysical values.
void validate(const SimSpec& spec);

// Shipped presets (presets/*.toml, embedded at build time).
std::vector<std::string> preset_names();
std::string preset_text(std::string_view name);  // throws listing the known presets
SimSpec spec_from_preset(std::string_view name);

// Rayleigh time of a grain, pi r sqrt(rho/G) / (0.1631 nu + 0.8766) [s], and
// the safe time step 0.2 t_R used when run.dt = 0 and as the warning threshold.
double rayleigh_time(const SimSpec& spec);
// What this machine allows validate() to accept: threads up to 4x its cores (a run may be
// repeated with a bigger machine's thread count, for its bit-for-bit results), and grains
// up to its physical memory at kBytesPerGrain (the measured peak is ~1.1 kB per grain in
// 3D, `siloflow bench`'s peak_bytes_per_grain, preparation and HDF5 buffers included).
inline constexpr double kBytesPerGrain = 1024.0;
// Physical bounds validate() holds every spec to (beyond them a run computed nothing
// meaningful, or 0 steps: a time over dt beyond int64 was taken as 0 and the run exited 0).
inline constexpr double kMaxSteps = 1e12;       // time steps of one phase (settle, discharge)
inline constexpr double kMinTimeStep = 1e-15;   // [s]
inline constexpr double kMaxGravity = 1e5;      // [m/s^2]
inline constexpr double kMaxSiloRadiusD = 1e5;  // [d] (the initial-state bound too)
int max_threads();
std::int64_t max_grains();
double safe_time_step(const SimSpec& spec);
double time_step(const SimSpec& spec);  // run.dt, or the safe one if dt = 0

// Steps between snapshots: stream.snapshot_every, or the interval over the time step.
std::int64_t snapshot_steps(const SimSpec& spec);

// The whole spec as TOML (every key), for the record of a run.
std::string to_toml(const SimSpec& spec);

}  // namespace siloflow::sim
