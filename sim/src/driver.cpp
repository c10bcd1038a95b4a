#include "siloflow/sim/driver.hpp"

#include <spdlog/logger.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "siloflow/common/atomic_file.hpp"
#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/run_stream.hpp"
#include "siloflow/sim/init_check.hpp"
#include "siloflow/sim/state_io.hpp"

namespace siloflow::sim {
namespace {

using Clock = std::chrono::steady_clock;

std::string with_step(const std::string& path, std::int64_t step) {
  // out.csv -> out.000123400.csv
  const std::filesystem::path p(path);
  char buf[32];
  std::snprintf(buf, sizeof buf, ".%09lld", static_cast<long long>(step));
  return (p.parent_path() / (p.stem().string() + buf + p.extension().string())).string();
}

std::string eta_text(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  char buf[32];
  const long s = std::lround(seconds);
  std::snprintf(buf, sizeof buf, "%ldm%02lds", s / 60, s % 60);
  return buf;
}

// Keys (section.key) whose lines differ between two to_toml() texts, io.* and stream.* aside,
// each as "key (old -> new)".
std::vector<std::pair<std::string, std::string>> changed_keys(const std::string& a, const std::string& b) {
  auto lines = [](const std::string& t) {
    std::map<std::string, std::string> m;
    std::istringstream in(t);
    std::string line, section;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      if (line.front() == '[') {
        section = line.substr(1, line.find(']') - 1);
        continue;
      }
      const auto eq = line.find(" = ");
      // outputs and streaming do not change the trajectory
      if (eq != std::string::npos && section != "io" && section != "stream")
        m[section + "." + line.substr(0, eq)] = line.substr(eq + 3);
    }
    return m;
  };
  const auto ma = lines(a), mb = lines(b);
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [k, v] : mb) {
    auto it = ma.find(k);
    if (it == ma.end() || it->second != v)
      out.emplace_back(k, k + " (" + (it == ma.end() ? "?" : it->second) + " -> " + v + ")");
  }
  return out;
}

}  // namespace

std::string make_run_id(const SimSpec& spec) {
  if (!spec.stream.run_id.empty()) return spec.stream.run_id;
  char date[32];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof date, "%Y%m%dT%H%M%S", std::localtime(&now));
  char buf[160];
  std::snprintf(buf, sizeof buf, "%dd-R%gd-seed%llu-%s-%d", spec.geometry.dim, spec.geometry.aperture_radius_d,
                static_cast<unsigned long long>(spec.run.seed), date, static_cast<int>(::getpid()));
  return buf;
}

proto::RunInfo run_info(const SimSpec& spec, const std::string& run_id, std::int64_t particles) {
  return run_info(spec, run_id, particles, time_step(spec), to_toml(spec));
}

proto::RunInfo run_info(const SimSpec& spec, const std::string& run_id, std::int64_t particles, double dt,
                        const std::string& spec_toml) {
  proto::RunInfo r;
  r.run_id = run_id;
  r.source = "siloflow sim";
  r.code_version = SILOFLOW_VERSION;
  r.dim = spec.geometry.dim;
  r.d = spec.d();
  r.aperture_radius = spec.aperture_radius();
  r.silo_radius = spec.silo_radius();
  r.density = spec.material.particle.density;
  r.gravity = spec.run.gravity;
  r.dt = dt;
  r.snapshot_every = snapshot_steps(spec);
  r.snapshot_interval = static_cast<double>(r.snapshot_every) * r.dt;
  r.seed = spec.run.seed;
  r.particles = particles;
  r.config_toml = spec_toml;
  return r;
}

namespace {

// One run of the driver: the spec's derived values worked out once (time step, step
// counts, the spec as TOML), the Simulation and the DriverState, the stream, and the
// outputs and progress lines at their intervals.
class Run {
 public:
  Run(const SimSpec& spec, spdlog::logger& log, const RunHooks& hooks)
      : spec_(spec),
        log_(log),
        hooks_(hooks),
        dt_(time_step(spec)),
        spec_toml_(to_toml(spec)),
        settle_steps_(static_cast<std::int64_t>(std::ceil(spec.run.settle_time / dt_))),
        discharge_steps_(static_cast<std::int64_t>(std::ceil(spec.run.discharge_time / dt_))),
        check_every_(std::max<std::int64_t>(1, static_cast<std::int64_t>(0.002 / dt_))),
        snap_every_(snapshot_steps(spec)) {}

  RunSummary execute() {
    warn_time_step();
    check_outputs();
    start();
    open_stream();
    first_checkpoint();
    t0_ = last_progress_ = last_heartbeat_ = Clock::now();
    step0_ = sim_->steps();
    loop();
    progress(true);
    end_stream();
    write_outputs(true);
    if (stream_) hooks_.sink->flush();
    return summary();
  }

 private:
  void warn_time_step() const {
    const double dt_safe = safe_time_step(spec_);
    if (spec_.run.dt > 0.0 && spec_.run.dt > dt_safe)
      log_.warn(
          "run.dt = {:.3g} s exceeds the safe step {:.3g} s (20% of the Rayleigh time {:.3g} s of this "
          "material); contacts may be under-resolved",
          spec_.run.dt, dt_safe, rayleigh_time(spec_));
  }

  // Every output path can be written, checked before any work (a run used to find a
  // missing directory only when it wrote its state at the end): its directory exists,
  // a file can be made in it (tried: access() says yes to root in /sys), the path is not
  // a directory itself, and its extension names the format written (HDF5: .h5 or .hdf5;
  // a state may be .csv).
  void check_outputs() const {
    auto extension = [](const char* key, const std::string& path, bool csv) {
      const std::string ext = std::filesystem::path(path).extension().string();
      if (path.empty() || ext == ".h5" || ext == ".hdf5" || (csv && ext == ".csv")) return;
      throw std::invalid_argument(std::string(key) + " = \"" + path + "\": the extension must be .h5 or .hdf5" +
                                  (csv ? " (HDF5) or .csv (text)" : " (the file is HDF5)"));
    };
    auto check = [](const char* key, const std::string& path, bool is_dir) {
      if (path.empty()) return;
      namespace fs = std::filesystem;
      const fs::path p(path);
      std::error_code ec;
      if (!is_dir && fs::is_directory(p, ec))
        throw std::invalid_argument(std::string(key) + " = \"" + path + "\": is a directory, not a file");
      const fs::path dir = is_dir ? p : (p.has_parent_path() ? p.parent_path() : fs::path("."));
      if (is_dir && !fs::exists(dir, ec)) {  // made by the run (create_directories): in its nearest existing parent
        fs::path up = dir.parent_path();
        while (!up.empty() && !fs::exists(up, ec)) up = up.parent_path();
        if (up.empty()) up = ".";
        if (const std::string why = common::cannot_make_files_in(up); !why.empty())
          throw std::invalid_argument(std::string(key) + " = \"" + path + "\": cannot make it in " + up.string() +
                                      " (" + why + ")");
        return;
      }
      if (!fs::is_directory(dir, ec))
        throw std::invalid_argument(std::string(key) + " = \"" + path + "\": the directory " + dir.string() +
                                    " does not exist");
      if (const std::string why = common::cannot_make_files_in(dir); !why.empty())
        throw std::invalid_argument(std::string(key) + " = \"" + path + "\": cannot make a file in " + dir.string() +
                                    " (" + why + ")");
    };
    check("io.state_file", spec_.io.state_file, false);
    check("io.checkpoint_file", spec_.io.checkpoint_file, false);
    check("io.progress_file", spec_.io.progress_file, false);
    check("io.vtk_dir", spec_.io.vtk_dir, true);
    extension("io.state_file", spec_.io.state_file, true);
    extension("io.checkpoint_file", spec_.io.checkpoint_file, false);
  }

  // A checkpoint continues only the run it was made for, with its grains intact: the silo
  // and the grains' sizes as it had them (geometry.*, particles.*: its grains were made
  // for them), its run id, a step count and time that are possible, and grains that pass
  // the initial-state checks (finite, inside the silo, no deep overlaps). Physics keys
  // (material, run) may change, with a warning (start()).
  void check_restart(const Checkpoint& cp) const {
    const std::string& path = spec_.io.restart_file;
    for (const auto& [key, change] : changed_keys(cp.spec_toml, spec_toml_))
      if ((key.rfind("geometry.", 0) == 0 || key.rfind("particles.", 0) == 0) && key != "particles.count")
        throw std::invalid_argument("io.restart_file " + path + ": " + change +
                                    ": its grains were made for the checkpoint's value; give that, or start afresh");
    if (!spec_.stream.run_id.empty() && !cp.driver.run_id.empty() && spec_.stream.run_id != cp.driver.run_id)
      throw std::invalid_argument("stream.run_id = \"" + spec_.stream.run_id + "\": io.restart_file " + path +
                                  " continues run \"" + cp.driver.run_id +
                                  "\" (leave stream.run_id out, or give that)");
    if (cp.sim.step < 0 || !std::isfinite(cp.sim.time) || cp.sim.time < 0)
      throw std::invalid_argument("io.restart_file " + path + ": step " + std::to_string(cp.sim.step) +
                                  " at t = " + std::to_string(cp.sim.time) +
                                  " s: not a state a run reaches (a damaged checkpoint?)");
    check_initial_state(spec_, cp.sim.grains, "io.restart_file " + path, true);
  }

  // steps since the aperture opened (or since the phase began)
  std::int64_t steps_since(double t) const { return std::llround((sim_->time() - t) / dt_); }

  // The grains: from a checkpoint, from a packing, or filled afresh.
  void start() {
    if (!spec_.io.restart_file.empty()) {
      Checkpoint cp = io::read_checkpoint(spec_.io.restart_file);
      check_restart(cp);
      sim_ = std::make_unique<Simulation>(spec_, cp.sim.grains);
      sim_->restore(std::move(cp.sim));
      ds_ = cp.driver;
      // a finished run continues when the new spec asks for more discharge
      if (ds_.phase == Phase::done && steps_since(ds_.open_time) < discharge_steps_) ds_.phase = Phase::discharge;
      std::string changed;
      for (const auto& [key, change] : changed_keys(cp.spec_toml, spec_toml_))
        changed += (changed.empty() ? "" : ", ") + change;
      if (!changed.empty())
        log_.warn("restart: {} differ from the checkpoint's run; the continuation is not the uninterrupted run",
                  changed);
      log_.info("restarted from {} at step {} (t = {:.6g} s)", spec_.io.restart_file, sim_->steps(), sim_->time());
      return;
    }
    if (!spec_.io.init_file.empty()) {
      // a loaded packing is taken as settled, so its first forces are those of the open
      // aperture (it may be a discharging state, grains in the aperture's plane)
      const bool open = spec_.geometry.kind == GeometryKind::silo && spec_.run.open_aperture;
      Particles grains = io::read_state(spec_.io.init_file, spec_.material.particle.density);
      check_initial_state(spec_, grains, "io.init_file " + spec_.io.init_file, open);
      sim_ = std::make_unique<Simulation>(spec_, std::move(grains), open);
      ds_.phase = Phase::discharge;
      log_.info("loaded {} grains from {}", sim_->particles().size(), spec_.io.init_file);
      mark_opening();
      return;
    }
    std::mt19937_64 rng(spec_.run.seed ^ 0x9e3779b97f4a7c15ULL);
    sim_ = std::make_unique<Simulation>(spec_, fill_silo(spec_, rng));
    log_.info("filled {} grains (dim {}, H = {} d, R = {} d), dt = {:.3g} s", sim_->particles().size(),
              spec_.geometry.dim, spec_.geometry.silo_radius_d, spec_.geometry.aperture_radius_d, dt_);
  }

  // The discharge starts now: the flow counters from here.
  void mark_opening() {
    ds_.phase_start = ds_.open_time = sim_->time();
    ds_.open_crossed = ds_.snap_crossed = sim_->counters().crossed;
    ds_.open_crossed_mass = ds_.snap_crossed_mass = sim_->counters().crossed_mass;
  }

  // The stream: run_start now, a snapshot every snapshot_steps() steps while discharging.
  void open_stream() {
    if (!hooks_.sink) return;
    if (ds_.run_id.empty()) ds_.run_id = make_run_id(spec_);
    stream_ = std::make_unique<proto::RunStream>(*hooks_.sink, ds_.run_id, ds_.stream_seq);
    log_.info("run {}: a snapshot every {} steps ({:.4g} s) while discharging, to the collector", ds_.run_id,
              snap_every_, static_cast<double>(snap_every_) * dt_);
    if (ds_.run_token.empty()) ds_.run_token = proto::make_run_token();  // a restart keeps its run's
    proto::RunInfo info =
        run_info(spec_, ds_.run_id, static_cast<std::int64_t>(sim_->particles().size()), dt_, spec_toml_);
    info.token = ds_.run_token;
    stream_->start(info);
    ds_.stream_seq = stream_->next_seq();
  }

  // A streamed run that keeps checkpoints writes its first one as it starts: a run killed
  // before its first periodic checkpoint (a power cut, a session's end) then continues from
  // its start under its own token, where a fresh sim's new token would be refused by the
  // recording that holds the run's first snapshots (docs/protocol.md, "One run, one sim").
  void first_checkpoint() {
    if (!stream_ || spec_.io.checkpoint_file.empty() || !spec_.io.restart_file.empty()) return;
    hooks_.sink->flush();
    io::write_checkpoint(spec_.io.checkpoint_file, Checkpoint{sim_->state(), ds_, spec_toml_});
  }

  void maybe_snapshot() {
    if (!stream_ || ds_.phase != Phase::discharge) return;
    if (steps_since(ds_.open_time) % snap_every_ != 0) return;
    const Particles& p = sim_->particles();
    proto::SnapshotHeader h;
    h.step = sim_->steps();
    h.time = sim_->time();
    h.discharge_time = sim_->time() - ds_.open_time;
    h.count = p.size();
    h.crossed = sim_->counters().crossed - ds_.snap_crossed;
    h.crossed_mass = sim_->counters().crossed_mass - ds_.snap_crossed_mass;
    proto::SnapshotArrays a{p.id, p.x, p.y, p.z, p.vx, p.vy, p.vz, {}};
    if (spec_.particles.polydispersity > 0) a.radius = p.radius;
    stream_->snapshot(h, a);
    ds_.snap_crossed = sim_->counters().crossed;
    ds_.snap_crossed_mass = sim_->counters().crossed_mass;
    ds_.stream_seq = stream_->next_seq();
    ++ds_.snapshots;
  }

  void maybe_heartbeat() {
    if (!stream_ || spec_.stream.heartbeat_seconds <= 0) return;
    const auto now = Clock::now();
    if (std::chrono::duration<double>(now - last_heartbeat_).count() < spec_.stream.heartbeat_seconds) return;
    last_heartbeat_ = now;
    stream_->heartbeat(
        {sim_->steps(), sim_->time(),
         std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
             .count()});
  }

  void write_outputs(bool final) {
    const std::int64_t st = sim_->steps();
    const auto& io = spec_.io;
    if (!io.state_file.empty() && (final || (io.state_every > 0 && st % io.state_every == 0)))
      io::write_state(final ? io.state_file : with_step(io.state_file, st), sim_->particles());
    if (!io.checkpoint_file.empty() && (final || (io.checkpoint_every > 0 && st % io.checkpoint_every == 0))) {
      // everything streamed so far is acknowledged first, so a run restarted from this checkpoint
      // continues its sequence without a hole the collector cannot fill
      if (hooks_.sink) hooks_.sink->flush();
      io::write_checkpoint(io.checkpoint_file, Checkpoint{sim_->state(), ds_, spec_toml_});
    }
    if (!io.vtk_dir.empty() && (final || st % io.vtk_every == 0)) {
      std::filesystem::create_directories(io.vtk_dir);
      char name[48];
      std::snprintf(name, sizeof name, "grains_%09lld.vtk", static_cast<long long>(st));
      io::write_vtk((std::filesystem::path(io.vtk_dir) / name).string(), sim_->particles(), sim_->time());
    }
  }

  void flow(RunSummary& r) const {
    r.discharge_time = ds_.phase >= Phase::discharge ? sim_->time() - ds_.open_time : 0.0;
    r.crossed = sim_->counters().crossed - ds_.open_crossed;
    if (r.discharge_time > 0) {
      r.flow_rate_mass = (sim_->counters().crossed_mass - ds_.open_crossed_mass) / r.discharge_time;
      r.flow_rate_grains = r.crossed / r.discharge_time;
    }
  }

  // io.progress_file: what the progress line says, for the study's views. The phase's
  // share done is by simulated time (settle: of run.settle_time, which it may end early).
  void write_progress(double rate, double eta, std::int64_t left_steps) {
    if (spec_.io.progress_file.empty()) return;
    const char* phase = ds_.phase == Phase::settle ? "settle" : ds_.phase == Phase::discharge ? "discharge" : "done";
    const double in_phase = sim_->time() - ds_.phase_start;
    const double length = ds_.phase == Phase::settle      ? static_cast<double>(settle_steps_) * dt_
                          : ds_.phase == Phase::discharge ? static_cast<double>(discharge_steps_) * dt_
                                                          : 0.0;
    nlohmann::json j = {
        {"phase", phase},
        {"step", sim_->steps()},
        {"time", sim_->time()},
        {"phase_time", in_phase},
        {"phase_length", length},
        {"fraction", length > 0 ? std::min(1.0, in_phase / length) : 1.0},
        {"steps_left", left_steps},
        {"eta_s", std::isfinite(eta) ? nlohmann::json(eta) : nlohmann::json(nullptr)},
        {"particle_steps_per_s", rate},
        {"particles", sim_->particles().size()},
        {"updated_unix", std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count()}};
    try {
      common::write_text_atomically(spec_.io.progress_file, j.dump());
    } catch (const std::exception& e) {  // only the views need it: say so once and go on
      if (!progress_warned_) log_.warn("io.progress_file: {} (the run goes on)", e.what());
      progress_warned_ = true;
    }
  }

  void progress(bool force) {
    if (spec_.io.progress_seconds <= 0.0) return;
    const auto now = Clock::now();
    if (!force && std::chrono::duration<double>(now - last_progress_).count() < spec_.io.progress_seconds) return;
    last_progress_ = now;
    const double wall = std::chrono::duration<double>(now - t0_).count();
    const double n = static_cast<double>(sim_->particles().size());
    const double rate = wall > 0 ? static_cast<double>(sim_->steps() - step0_) * n / wall : 0;
    RunSummary r;
    flow(r);
    std::int64_t left_steps = 0;
    if (ds_.phase == Phase::settle)
      left_steps = settle_steps_ - static_cast<std::int64_t>((sim_->time() - ds_.phase_start) / dt_) + discharge_steps_;
    else if (ds_.phase == Phase::discharge)
      left_steps = discharge_steps_ - steps_since(ds_.open_time);
    const double eta = rate > 0 ? static_cast<double>(left_steps) * n / rate : NAN;
    write_progress(rate, eta, left_steps);
    log_.info(
        "{:<9} step {:>9}  t = {:8.4f} s  in silo {:>7}  W = {:8.4g} kg/s ({:7.1f} grains/s)  "
        "{:.3g} particle-steps/s  ETA {}",
        ds_.phase == Phase::settle ? "settle" : (ds_.phase == Phase::discharge ? "discharge" : "done"), sim_->steps(),
        sim_->time(), sim_->grains_above_aperture(), r.flow_rate_mass, r.flow_rate_grains, rate, eta_text(eta));
  }

  // Settled (or settle_time reached): open the aperture. Returns true when it did.
  bool settle_done() {
    const std::int64_t in_phase = steps_since(ds_.phase_start);
    const bool timed_out = in_phase >= settle_steps_;
    const bool settled = in_phase > 0 && in_phase % check_every_ == 0 && sim_->max_speed() < spec_.run.settle_speed;
    if (!timed_out && !settled) return false;
    log_.info("settled at t = {:.4f} s (largest speed {:.3g} m/s{})", sim_->time(), sim_->max_speed(),
              settled ? "" : ", settle_time reached");
    ds_.phase = Phase::discharge;
    mark_opening();
    if (spec_.geometry.kind == GeometryKind::silo && spec_.run.open_aperture) {
      sim_->set_aperture_open(true);
      log_.info("aperture open (R = {} d)", spec_.geometry.aperture_radius_d);
    }
    maybe_snapshot();
    return true;
  }

  // An end asked for from outside: a signal, or the analyzer's stop (the run converged).
  bool asked_to_end() {
    if (hooks_.stop && hooks_.stop->load(std::memory_order_relaxed)) {
      end_reason_ = "interrupted";
      log_.warn("interrupted at step {} (t = {:.4f} s): writing the final outputs", sim_->steps(), sim_->time());
      return true;
    }
    if (hooks_.stream_lost && sim_->steps() % 100 == 0 && hooks_.stream_lost()) {
      end_reason_ = "stream_lost";
      log_.error(
          "stream.required: the stream to the collector stopped; the run stops at step {} (t = {:.4f} s) and writes "
          "its outputs (continue it with io.restart_file once a collector listens, or set stream.required = false "
          "to run unstreamed)",
          sim_->steps(), sim_->time());
      return true;
    }
    if (hooks_.stop_requested && sim_->steps() % 100 == 0 && hooks_.stop_requested()) {
      end_reason_ = "stopped";
      log_.info("stop requested at step {} (t = {:.4f} s): the run's estimates have converged", sim_->steps(),
                sim_->time());
      return true;
    }
    return false;
  }

  void loop() {
    while (ds_.phase != Phase::done) {
      if (ds_.phase == Phase::settle) {
        if (settle_done()) continue;
      } else if (ds_.phase == Phase::discharge && steps_since(ds_.open_time) >= discharge_steps_) {
        ds_.phase = Phase::done;
        break;
      }
      if (asked_to_end()) break;
      sim_->step();
      maybe_snapshot();
      if (hooks_.on_step) hooks_.on_step(*sim_, ds_);
      write_outputs(false);
      progress(false);
      maybe_heartbeat();
    }
  }

  void end_stream() {
    if (!stream_) return;
    proto::RunEnd e;
    e.reason = end_reason_;
    e.steps = sim_->steps();
    e.time = sim_->time();
    e.snapshots = ds_.snapshots;
    e.crossed = sim_->counters().crossed - ds_.open_crossed;
    e.crossed_mass = sim_->counters().crossed_mass - ds_.open_crossed_mass;
    e.discharge_time = ds_.phase >= Phase::discharge ? sim_->time() - ds_.open_time : 0.0;
    stream_->end(e);
    // ds_.stream_seq stays the run_end's number: a run continued from the final checkpoint
    // (an interrupted run resumed, or one given more discharge time) sends its next snapshot
    // with it, and the collector lets that supersede the run_end
  }

  RunSummary summary() const {
    RunSummary r;
    r.steps = sim_->steps();
    r.time = sim_->time();
    r.grains = static_cast<std::int64_t>(sim_->particles().size());
    r.wall_seconds = std::chrono::duration<double>(Clock::now() - t0_).count();
    r.particle_steps_per_second =
        r.wall_seconds > 0 ? static_cast<double>(sim_->steps() - step0_) * r.grains / r.wall_seconds : 0.0;
    flow(r);
    r.snapshots = ds_.snapshots;
    r.end_reason = end_reason_;
    log_.info("done: {} steps, t = {:.4f} s, W = {:.5g} kg/s ({:.1f} grains/s over {:.3f} s), {:.3g} particle-steps/s",
              r.steps, r.time, r.flow_rate_mass, r.flow_rate_grains, r.discharge_time, r.particle_steps_per_second);
    return r;
  }

  const SimSpec& spec_;
  spdlog::logger& log_;
  const RunHooks& hooks_;
  const double dt_;
  const std::string spec_toml_;
  const std::int64_t settle_steps_, discharge_steps_, check_every_, snap_every_;
  DriverState ds_;
  std::unique_ptr<Simulation> sim_;
  std::unique_ptr<proto::RunStream> stream_;
  std::string end_reason_ = "completed";
  Clock::time_point t0_, last_progress_, last_heartbeat_;
  std::int64_t step0_ = 0;
  bool progress_warned_ = false;
};

}  // namespace

RunSummary run(const SimSpec& spec, spdlog::logger& log, const RunHooks& hooks) {
  return Run(spec, log, hooks).execute();
}

}  // namespace siloflow::sim
