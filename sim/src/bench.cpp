#include "siloflow/sim/bench.hpp"

#include <spdlog/logger.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "siloflow/proto/run_stream.hpp"
#include "siloflow/sim/driver.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/state_io.hpp"

namespace siloflow::sim {
namespace {

SimSpec bench_spec(const BenchSpec& b, double youngs_modulus) {
  SimSpec s;
  s.geometry.kind = GeometryKind::silo;
  s.geometry.dim = b.dim;
  if (b.dim == 3) {
    const double f = std::cbrt(static_cast<double>(b.particles) / 20000.0);
    s.geometry.silo_radius_d = 10.0 * f;
    s.geometry.aperture_radius_d = 3.0;
  } else {
    const double f = std::sqrt(static_cast<double>(b.particles) / 10000.0);
    s.geometry.silo_radius_d = 50.0 * f;
    s.geometry.aperture_radius_d = 5.0;
  }
  s.particles.count = b.particles;
  s.particles.diameter = 1e-3;
  s.material.particle = {youngs_modulus, 0.2, 2500.0};
  s.material.wall = s.material.particle;
  s.material.restitution = s.material.wall_restitution = 0.8;
  s.material.friction = s.material.wall_friction = 0.5;
  s.run.threads = b.threads;
  s.run.seed = b.seed;
  // softer stages: their own safe step, never below the benchmark's
  s.run.dt = std::max(b.dt, safe_time_step(s));
  s.io.progress_seconds = 0;
  return s;
}

// Continues `state` under a new spec (other modulus / step).
std::unique_ptr<Simulation> continue_with(const SimSpec& s, Simulation::State state) {
  auto sim = std::make_unique<Simulation>(s, state.grains);
  sim->restore(std::move(state));
  return sim;
}

double contacts_per_grain(const Simulation& sim) {
  const auto& p = sim.particles();
  const auto& l = sim.neighbor_list();
  std::int64_t c = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    for (auto k = l.begin(i); k < l.end(i); ++k) {
      const auto j = l.partner(k);
      c += norm(p.position(i) - p.position(j)) < p.radius[i] + p.radius[j];
    }
  return p.size() ? 2.0 * c / p.size() : 0.0;
}

}  // namespace

// Long (~100 lines) on purpose: one timed experiment read top to bottom (prepare or load the
// steady state, warm up, time, report), each step a few lines that share the timing variables.
BenchResult run_bench(const BenchSpec& b, spdlog::logger& log, proto::Sink* sink) {
  const double E = 7.2e10;
  std::filesystem::path cache;
  if (!b.cache_dir.empty()) {
    cache = std::filesystem::path(b.cache_dir) /
            ("silo_d" + std::to_string(b.dim) + "_n" + std::to_string(b.particles) + "_s" + std::to_string(b.seed) +
             "_w" + std::to_string(static_cast<long>(std::lround(b.warmup_time * 1e4))) + ".h5");
  }
  std::unique_ptr<Simulation> sim;
  const SimSpec stiff = bench_spec(b, E);
  if (!cache.empty() && std::filesystem::exists(cache)) {
    log.info("bench: steady state from cache {}", cache.string());
    sim = continue_with(stiff, io::read_checkpoint(cache.string()).sim);
  } else {
    const auto t0 = std::chrono::steady_clock::now();
    std::mt19937_64 rng(b.seed);
    SimSpec soft = bench_spec(b, E / 1000.0);
    sim = std::make_unique<Simulation>(soft, fill_silo(soft, rng));
    log.info("bench: preparing {}D silo, {} grains (H = {:.3g} d, R = {:.3g} d): settling at E/1000, dt = {:.3g} s",
             b.dim, b.particles, soft.geometry.silo_radius_d, soft.geometry.aperture_radius_d, sim->dt());
    const double settle_max = 0.3;
    while (sim->time() < settle_max) {
      sim->run_steps(200);
      if (sim->max_speed() < 0.02 && sim->time() > 0.02) break;
    }
    // open while soft, let the discharge develop, then stiffen by decades while it flows
    sim->set_aperture_open(true);
    {
      const double until = sim->time() + 0.05;
      while (sim->time() < until) sim->run_steps(100);
    }
    log.info("bench: settled and opened soft at t = {:.3f} s ({} grains through); raising E by decades", sim->time(),
             sim->counters().crossed);
    for (double f : {100.0, 10.0, 1.0}) {
      SimSpec s = bench_spec(b, E / f);
      sim = continue_with(s, sim->state());
      const double until = sim->time() + (f > 1.0 ? 0.003 : b.warmup_time);
      while (sim->time() < until) sim->run_steps(100);
      log.info("bench: E = {:.3g} Pa, dt = {:.3g} s, flowing, largest speed {:.3g} m/s", E / f, sim->dt(),
               sim->max_speed());
    }
    log.info("bench: prepared in {:.0f} s ({} grains through)",
             std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), sim->counters().crossed);
    if (!cache.empty()) {
      std::filesystem::create_directories(cache.parent_path());
      io::write_checkpoint(cache.string(), Checkpoint{sim->state(), DriverState{}, to_toml(stiff)});
    }
  }

  const std::int64_t builds0 = sim->neighbor_list().builds();
  const std::int64_t crossed0 = sim->counters().crossed;
  // streaming while timed: run_start first (untimed), then a snapshot every snapshot_every steps
  std::unique_ptr<proto::RunStream> stream;
  if (sink && b.snapshot_every > 0) {
    stream =
        std::make_unique<proto::RunStream>(*sink, "bench-" + std::to_string(b.dim) + "d-" +
                                                      std::to_string(b.particles) + "-" + std::to_string(::getpid()));
    stream->start(run_info(stiff, stream->run_id(), static_cast<std::int64_t>(sim->particles().size())));
  }
  std::int64_t snaps = 0;
  const auto t0 = std::chrono::steady_clock::now();
  if (!stream) {
    sim->run_steps(b.steps);
  } else {
    std::int64_t done = 0, last_crossed = sim->counters().crossed;
    double last_mass = sim->counters().crossed_mass;
    while (done < b.steps) {
      const std::int64_t k = std::min(b.snapshot_every, b.steps - done);
      sim->run_steps(k);
      done += k;
      const Particles& p = sim->particles();
      proto::SnapshotHeader h{sim->steps(),
                              sim->time(),
                              sim->time(),
                              p.size(),
                              sim->counters().crossed - last_crossed,
                              sim->counters().crossed_mass - last_mass,
                              0};
      last_crossed = sim->counters().crossed;
      last_mass = sim->counters().crossed_mass;
      stream->snapshot(h, {p.id, p.x, p.y, p.z, p.vx, p.vy, p.vz, {}});
      ++snaps;
    }
    stream->end({});
    sink->flush();
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  BenchResult r;
  r.seconds = secs;
  r.particle_steps_per_second = secs > 0 ? static_cast<double>(b.steps) * sim->particles().size() / secs : 0.0;
  r.grains_in_silo = sim->grains_above_aperture();
  r.flow_rate_grains = (sim->counters().crossed - crossed0) / (b.steps * sim->dt());
  r.list_builds = sim->neighbor_list().builds() - builds0;
  r.neighbors_per_grain =
      sim->particles().size() ? double(sim->neighbor_list().entries()) / sim->particles().size() : 0;
  r.contacts_per_grain = contacts_per_grain(*sim);
  r.snapshots = snaps;
  r.H_d = stiff.geometry.silo_radius_d;
  r.R_d = stiff.geometry.aperture_radius_d;
  return r;
}

}  // namespace siloflow::sim
