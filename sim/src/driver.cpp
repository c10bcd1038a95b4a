#include "siloflow/sim/driver.hpp"

#include <spdlog/logger.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>

#include <unistd.h>

#include <ctime>

#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/run_stream.hpp"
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

// Keys (section.key) whose lines differ between two to_toml() texts, io.* and stream.* aside.
std::string changed_keys(const std::string& a, const std::string& b) {
  auto lines = [](const std::string& t) {
    std::map<std::string, std::string> m;
    std::istringstream in(t);
    std::string line, section;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      if (line.front() == '[') { section = line.substr(1, line.find(']') - 1); continue; }
      const auto eq = line.find(" = ");
      // outputs and streaming do not change the trajectory
      if (eq != std::string::npos && section != "io" && section != "stream") m[section + "." + line.substr(0, eq)] = line.substr(eq + 3);
    }
    return m;
  };
  const auto ma = lines(a), mb = lines(b);
  std::string out;
  for (const auto& [k, v] : mb) {
    auto it = ma.find(k);
    if (it == ma.end() || it->second != v)
      out += (out.empty() ? "" : ", ") + k + " (" + (it == ma.end() ? "?" : it->second) + " -> " + v + ")";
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
  r.dt = time_step(spec);
  r.snapshot_every = snapshot_steps(spec);
  r.snapshot_interval = static_cast<double>(r.snapshot_every) * r.dt;
  r.seed = spec.run.seed;
  r.particles = particles;
  r.config_toml = to_toml(spec);
  return r;
}

RunSummary run(const SimSpec& spec, spdlog::logger& log, const RunHooks& hooks) {
  const auto& on_step = hooks.on_step;
  const double dt = time_step(spec);
  const double dt_safe = safe_time_step(spec);
  if (spec.run.dt > 0.0 && spec.run.dt > dt_safe)
    log.warn("run.dt = {:.3g} s exceeds the safe step {:.3g} s (20% of the Rayleigh time {:.3g} s of this "
             "material); contacts may be under-resolved",
             spec.run.dt, dt_safe, rayleigh_time(spec));

  DriverState ds;
  std::unique_ptr<Simulation> sim;
  if (!spec.io.restart_file.empty()) {
    Checkpoint cp = io::read_checkpoint(spec.io.restart_file);
    sim = std::make_unique<Simulation>(spec, cp.sim.grains);
    sim->restore(std::move(cp.sim));
    ds = cp.driver;
    // a finished run continues when the new spec asks for more discharge
    if (ds.phase == Phase::done &&
        std::llround((sim->time() - ds.open_time) / dt) < static_cast<std::int64_t>(std::ceil(spec.run.discharge_time / dt)))
      ds.phase = Phase::discharge;
    const auto changed = changed_keys(cp.spec_toml, to_toml(spec));
    if (!changed.empty())
      log.warn("restart: {} differ from the checkpoint's run; the continuation is not the uninterrupted run",
               changed);
    log.info("restarted from {} at step {} (t = {:.6g} s)", spec.io.restart_file, sim->steps(), sim->time());
  } else if (!spec.io.init_file.empty()) {
    sim = std::make_unique<Simulation>(spec, io::read_state(spec.io.init_file, spec.material.particle.density));
    // a loaded packing is taken as settled
    ds.phase = Phase::discharge;
    if (spec.geometry.kind == GeometryKind::silo) sim->set_aperture_open(spec.run.open_aperture);
    log.info("loaded {} grains from {}", sim->particles().size(), spec.io.init_file);
  } else {
    std::mt19937_64 rng(spec.run.seed ^ 0x9e3779b97f4a7c15ULL);
    sim = std::make_unique<Simulation>(spec, fill_silo(spec, rng));
    log.info("filled {} grains (dim {}, H = {} d, R = {} d), dt = {:.3g} s", sim->particles().size(),
             spec.geometry.dim, spec.geometry.silo_radius_d, spec.geometry.aperture_radius_d, dt);
  }
  if (ds.phase == Phase::discharge && ds.open_time == 0.0 && spec.io.restart_file.empty()) {
    ds.phase_start = ds.open_time = sim->time();
    ds.open_crossed = ds.snap_crossed = sim->counters().crossed;
    ds.open_crossed_mass = ds.snap_crossed_mass = sim->counters().crossed_mass;
  }

  // the stream: run_start now, a snapshot every snapshot_steps() steps while discharging
  std::unique_ptr<proto::RunStream> stream;
  const std::int64_t snap_every = snapshot_steps(spec);
  if (hooks.sink) {
    if (ds.run_id.empty()) ds.run_id = make_run_id(spec);
    stream = std::make_unique<proto::RunStream>(*hooks.sink, ds.run_id, ds.stream_seq);
    log.info("run {}: a snapshot every {} steps ({:.4g} s) while discharging, to the collector", ds.run_id,
             snap_every, static_cast<double>(snap_every) * dt);
    stream->start(run_info(spec, ds.run_id, static_cast<std::int64_t>(sim->particles().size())));
    ds.stream_seq = stream->next_seq();
  }
  auto last_heartbeat = Clock::now();
  auto maybe_snapshot = [&] {
    if (!stream || ds.phase != Phase::discharge) return;
    const std::int64_t since_open = std::llround((sim->time() - ds.open_time) / dt);
    if (since_open % snap_every != 0) return;
    const Particles& p = sim->particles();
    proto::SnapshotHeader h;
    h.step = sim->steps();
    h.time = sim->time();
    h.discharge_time = sim->time() - ds.open_time;
    h.count = p.size();
    h.crossed = sim->counters().crossed - ds.snap_crossed;
    h.crossed_mass = sim->counters().crossed_mass - ds.snap_crossed_mass;
    proto::SnapshotArrays a{p.id, p.x, p.y, p.z, p.vx, p.vy, p.vz, {}};
    if (spec.particles.polydispersity > 0) a.radius = p.radius;
    stream->snapshot(h, a);
    ds.snap_crossed = sim->counters().crossed;
    ds.snap_crossed_mass = sim->counters().crossed_mass;
    ds.stream_seq = stream->next_seq();
    ++ds.snapshots;
  };
  auto maybe_heartbeat = [&] {
    if (!stream || spec.stream.heartbeat_seconds <= 0) return;
    const auto now = Clock::now();
    if (std::chrono::duration<double>(now - last_heartbeat).count() < spec.stream.heartbeat_seconds) return;
    last_heartbeat = now;
    stream->heartbeat({sim->steps(), sim->time(),
                       std::chrono::duration_cast<std::chrono::nanoseconds>(
                           std::chrono::system_clock::now().time_since_epoch()).count()});
  };
  std::string end_reason = "completed";

  const auto t0 = Clock::now();
  auto last_progress = t0;
  const std::int64_t step0 = sim->steps();
  const std::int64_t settle_steps = static_cast<std::int64_t>(std::ceil(spec.run.settle_time / dt));
  const std::int64_t discharge_steps = static_cast<std::int64_t>(std::ceil(spec.run.discharge_time / dt));
  const std::int64_t check_every = std::max<std::int64_t>(1, static_cast<std::int64_t>(0.002 / dt));

  auto write_outputs = [&](bool final) {
    const std::int64_t st = sim->steps();
    if (!spec.io.state_file.empty() && (final || (spec.io.state_every > 0 && st % spec.io.state_every == 0)))
      io::write_state(final ? spec.io.state_file : with_step(spec.io.state_file, st), sim->particles());
    if (!spec.io.checkpoint_file.empty() &&
        (final || (spec.io.checkpoint_every > 0 && st % spec.io.checkpoint_every == 0))) {
      // everything streamed so far is acknowledged first, so a run restarted from this checkpoint
      // continues its sequence without a hole the collector cannot fill
      if (hooks.sink) hooks.sink->flush();
      io::write_checkpoint(spec.io.checkpoint_file, Checkpoint{sim->state(), ds, to_toml(spec)});
    }
    if (!spec.io.vtk_dir.empty() && (final || st % spec.io.vtk_every == 0)) {
      std::filesystem::create_directories(spec.io.vtk_dir);
      char name[48];
      std::snprintf(name, sizeof name, "grains_%09lld.vtk", static_cast<long long>(st));
      io::write_vtk((std::filesystem::path(spec.io.vtk_dir) / name).string(), sim->particles(), sim->time());
    }
  };

  auto flow = [&](RunSummary& r) {
    r.discharge_time = ds.phase >= Phase::discharge ? sim->time() - ds.open_time : 0.0;
    r.crossed = sim->counters().crossed - ds.open_crossed;
    if (r.discharge_time > 0) {
      r.flow_rate_mass = (sim->counters().crossed_mass - ds.open_crossed_mass) / r.discharge_time;
      r.flow_rate_grains = r.crossed / r.discharge_time;
    }
  };

  auto progress = [&](bool force) {
    if (spec.io.progress_seconds <= 0.0) return;
    const auto now = Clock::now();
    if (!force && std::chrono::duration<double>(now - last_progress).count() < spec.io.progress_seconds) return;
    last_progress = now;
    const double wall = std::chrono::duration<double>(now - t0).count();
    const double rate = wall > 0 ? static_cast<double>(sim->steps() - step0) * sim->particles().size() / wall : 0;
    RunSummary r;
    flow(r);
    std::int64_t left_steps = 0;
    if (ds.phase == Phase::settle)
      left_steps = settle_steps - static_cast<std::int64_t>((sim->time() - ds.phase_start) / dt) + discharge_steps;
    else if (ds.phase == Phase::discharge)
      left_steps = discharge_steps - static_cast<std::int64_t>(std::llround((sim->time() - ds.open_time) / dt));
    const double eta = rate > 0 ? static_cast<double>(left_steps) * sim->particles().size() / rate : NAN;
    log.info("{:<9} step {:>9}  t = {:8.4f} s  in silo {:>7}  W = {:8.4g} kg/s ({:7.1f} grains/s)  "
             "{:.3g} particle-steps/s  ETA {}",
             ds.phase == Phase::settle ? "settle" : (ds.phase == Phase::discharge ? "discharge" : "done"),
             sim->steps(), sim->time(), sim->grains_above_aperture(), r.flow_rate_mass, r.flow_rate_grains, rate,
             eta_text(eta));
  };

  while (ds.phase != Phase::done) {
    if (ds.phase == Phase::settle) {
      const std::int64_t in_phase = std::llround((sim->time() - ds.phase_start) / dt);
      const bool timed_out = in_phase >= settle_steps;
      const bool settled = in_phase > 0 && in_phase % check_every == 0 && sim->max_speed() < spec.run.settle_speed;
      if (timed_out || settled) {
        log.info("settled at t = {:.4f} s (largest speed {:.3g} m/s{})", sim->time(), sim->max_speed(),
                 settled ? "" : ", settle_time reached");
        ds.phase = Phase::discharge;
        ds.phase_start = ds.open_time = sim->time();
        ds.open_crossed = ds.snap_crossed = sim->counters().crossed;
        ds.open_crossed_mass = ds.snap_crossed_mass = sim->counters().crossed_mass;
        if (spec.geometry.kind == GeometryKind::silo && spec.run.open_aperture) {
          sim->set_aperture_open(true);
          log.info("aperture open (R = {} d)", spec.geometry.aperture_radius_d);
        }
        maybe_snapshot();
        continue;
      }
    } else if (ds.phase == Phase::discharge) {
      if (std::llround((sim->time() - ds.open_time) / dt) >= discharge_steps) {
        ds.phase = Phase::done;
        break;
      }
    }
    if (hooks.stop && hooks.stop->load(std::memory_order_relaxed)) {
      end_reason = "interrupted";
      log.warn("interrupted at step {} (t = {:.4f} s): writing the final outputs", sim->steps(), sim->time());
      break;
    }
    if (hooks.stop_requested && sim->steps() % 100 == 0 && hooks.stop_requested()) {
      end_reason = "stopped";
      log.info("stop requested at step {} (t = {:.4f} s): the run's estimates have converged", sim->steps(),
               sim->time());
      break;
    }
    sim->step();
    maybe_snapshot();
    if (on_step) on_step(*sim, ds);
    write_outputs(false);
    progress(false);
    maybe_heartbeat();
  }
  progress(true);
  if (stream) {
    proto::RunEnd e;
    e.reason = end_reason;
    e.steps = sim->steps();
    e.time = sim->time();
    e.snapshots = ds.snapshots;
    e.crossed = sim->counters().crossed - ds.open_crossed;
    e.crossed_mass = sim->counters().crossed_mass - ds.open_crossed_mass;
    e.discharge_time = ds.phase >= Phase::discharge ? sim->time() - ds.open_time : 0.0;
    stream->end(e);
    // ds.stream_seq stays the run_end's number: a run continued from the final checkpoint
    // (an interrupted run resumed, or one given more discharge time) sends its next snapshot
    // with it, and the collector lets that supersede the run_end
  }
  write_outputs(true);
  if (stream) hooks.sink->flush();

  RunSummary r;
  r.steps = sim->steps();
  r.time = sim->time();
  r.grains = static_cast<std::int64_t>(sim->particles().size());
  r.wall_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  r.particle_steps_per_second =
      r.wall_seconds > 0 ? static_cast<double>(sim->steps() - step0) * r.grains / r.wall_seconds : 0.0;
  flow(r);
  r.snapshots = ds.snapshots;
  r.end_reason = end_reason;
  log.info("done: {} steps, t = {:.4f} s, W = {:.5g} kg/s ({:.1f} grains/s over {:.3f} s), {:.3g} particle-steps/s",
           r.steps, r.time, r.flow_rate_mass, r.flow_rate_grains, r.discharge_time, r.particle_steps_per_second);
  return r;
}

}  // namespace siloflow::sim
