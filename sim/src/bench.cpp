#include "siloflow/sim/bench.hpp"

#include <fmt/format.h>
#include <spdlog/logger.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <numbers>
#include <numeric>
#include <random>
#include <string>

#include "siloflow/proto/run_stream.hpp"
#include "siloflow/sim/contact_batch.hpp"
#include "siloflow/sim/deposit.hpp"
#include "siloflow/sim/driver.hpp"
#include "siloflow/sim/forces.hpp"
#include "siloflow/sim/init_check.hpp"
#include "siloflow/sim/morton.hpp"
#include "siloflow/sim/simulation.hpp"
#include "siloflow/sim/state_io.hpp"

namespace siloflow::sim {
namespace {

SimSpec bench_spec(const BenchSpec& b, double youngs_modulus) {
  SimSpec s;
  s.geometry.kind = GeometryKind::silo;
  s.geometry.dim = b.dim;
  // above the reference N, wider, not taller: the packing keeps the reference's height, so
  // every stage of the preparation lasts as long at any N (a taller one needs longer stages);
  // below it, smaller in every direction
  const double f = static_cast<double>(b.particles) / (b.dim == 3 ? 20000.0 : 10000.0);
  const double grow = f >= 1.0 ? (b.dim == 3 ? std::sqrt(f) : f) : (b.dim == 3 ? std::cbrt(f) : std::sqrt(f));
  s.geometry.silo_radius_d = (b.dim == 3 ? 10.0 : 50.0) * grow;
  s.geometry.aperture_radius_d = b.dim == 3 ? 3.0 : 5.0;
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
  s.run.sort_every = b.sort_every;
  s.run.simd = b.simd;
  s.run.prefetch_from = b.prefetch_from;
  s.io.progress_seconds = 0;
  return s;
}

// Preparation only (stage 2): every grain's v and w times exp(-rate t), the deposited
// bed's ringing as it takes up its weight.
struct Damping {
  double rate = 0.0;  // [1/s]; 0: none
  void apply(Simulation& sim, double t) const {
    if (rate <= 0.0) return;
    const double f = std::exp(-rate * t);
    Particles& p = sim.particles();
    for (auto* v : {&p.vx, &p.vy, &p.vz, &p.wx, &p.wy, &p.wz})
      for (double& c : *v) c *= f;
  }
};

// Runs until simulated time `until` (or until `done` says so), damping every 10 steps,
// logging the stage's progress every 5 s of wall time.
template <class Done>
void advance(Simulation& sim, double until, const std::string& stage, spdlog::logger& log, Done&& done,
             const std::atomic<bool>* stop, Damping damp = {}) {
  using clock = std::chrono::steady_clock;
  const double t0 = sim.time();
  const auto start = clock::now();
  auto last = start;
  while (sim.time() < until && !done()) {
    if (stop && stop->load()) throw BenchInterrupted();
    for (int k = 0; k < 10; ++k) {
      sim.run_steps(10);
      damp.apply(sim, 10 * sim.dt());
    }
    const auto now = clock::now();
    if (now - last >= std::chrono::seconds(5)) {
      last = now;
      const double f = (sim.time() - t0) / (until - t0);
      const double s = std::chrono::duration<double>(now - start).count();
      log.info("bench: {}: {:3.0f} % (t = {:.4f} s of {:.4f} s), {:.0f} s, at most {:.0f} s to go", stage, 100 * f,
               sim.time(), until, s, f > 0 ? std::max(0.0, s * (1 - f) / f) : 0.0);
    }
  }
}
void advance(Simulation& sim, double until, const std::string& stage, spdlog::logger& log,
             const std::atomic<bool>* stop, Damping damp = {}) {
  advance(
      sim, until, stage, log, [] { return false; }, stop, damp);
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
             "_w" + std::to_string(static_cast<long>(std::lround(b.warmup_time * 1e4))) + "_p6.h5");
  }
  std::unique_ptr<Simulation> sim;
  const SimSpec stiff = bench_spec(b, E);
  if (!b.state_file.empty()) {
    Particles grains = io::read_state(b.state_file, stiff.material.particle.density);
    check_initial_state(stiff, grains, "bench --state " + b.state_file, /*aperture_open=*/true);
    log.info("bench: {} grains from {}; {} untimed steps at full stiffness build the contact histories", grains.size(),
             b.state_file, b.state_warmup_steps);
    sim = std::make_unique<Simulation>(stiff, std::move(grains), /*aperture_open=*/true);
    sim->run_steps(b.state_warmup_steps);
  } else if (!cache.empty() && std::filesystem::exists(cache)) {
    log.info("bench: steady state from cache {}", cache.string());
    sim = continue_with(stiff, io::read_checkpoint(cache.string()).sim);
  } else {
    const auto t0 = std::chrono::steady_clock::now();
    std::mt19937_64 rng(b.seed);
    // 1. the packing by sequential deposition (deposit.hpp): at rest, every grain on its
    // supports, in seconds. It replaces `_p5`'s fill on a lattice and settle at E/1e4 until
    // every grain was slower than 0.02 m/s: 20,600 steps at 2e4 grains, to its cap at 1e6
    // (1 h 38 min in 2D, 1 h 02 min in 3D: half of those preparations)
    const SimSpec soft = bench_spec(b, E / 1000.0);
    log.info("bench: preparing {}D silo, {} grains (H = {:.3g} d, R = {:.3g} d): sequential deposition", b.dim,
             b.particles, soft.geometry.silo_radius_d, soft.geometry.aperture_radius_d);
    auto last = t0;
    Particles grains = deposit_silo(soft, rng, [&](std::int64_t k) {
      const auto now = std::chrono::steady_clock::now();
      if (now - last < std::chrono::seconds(5) && k < b.particles) return;
      last = now;
      log.info("bench: 1/5 deposition: {} of {} grains placed, {:.0f} s", k, b.particles,
               std::chrono::duration<double>(now - t0).count());
      if (b.stop && b.stop->load()) throw BenchInterrupted();
    });
    double settled = 0.0;
    for (double z : grains.z) settled = std::max(settled, z);
    // the stages below last longer in a taller packing (a sound crossing, and the settling
    // back after each rise of E, scale with its height): the 20,000-grain reference
    // packing, ~58 d high, is the unit (the bench's silos keep about that height)
    const double tall = std::max(1.0, settled / (58.0 * soft.particles.diameter));
    // 2. the deposited grains touch at zero overlap: let go under gravity, the bed would
    // swing to twice its equilibrium compression and back, and ring (a deposited 2D packing
    // also collapses slowly, undamped: it is stable grain by grain, not as a whole). So it
    // relaxes at E/1000, aperture closed, every grain damped at 1200 / s (about twice the
    // lowest compression mode of a 58 d bed, ~600 rad/s), for 5 ms (x tall)
    sim = std::make_unique<Simulation>(soft, std::move(grains));
    log.info("bench: deposited in {:.0f} s ({:.0f} d high: stages x {:.2f}); relaxing at E/1000, dt = {:.3g} s",
             std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
             settled / soft.particles.diameter, tall, sim->dt());
    advance(*sim, sim->time() + 0.005 * tall, "2/5 relaxing at E/1000, aperture closed", log, b.stop,
            Damping{1200.0 / tall});
    log.info("bench: relaxed at t = {:.4f} s: {:.3f} contacts per grain, largest speed {:.3g} m/s", sim->time(),
             contacts_per_grain(*sim), sim->max_speed());
    // 3. open at E/1000 and let the discharge (with re-insertion) develop for 0.02 s
    sim->set_aperture_open(true);
    advance(*sim, sim->time() + 0.02, "3/5 discharging at E/1000", log, b.stop);
    log.info(
        "bench: opened soft at t = {:.3f} s ({} grains through, {:.3f} contacts per grain); raising E by quarter "
        "decades",
        sim->time(), sim->counters().crossed, contacts_per_grain(*sim));
    // 4. E x 10^(1/4) per sub-stage, 0.75 ms each (about a sound crossing of the packing at
    // E/100): the packing follows each small rise instead of springing up. Decade jumps
    // (0.003 s each) left the 20,000-grain state dilated: 1.76 contacts per grain against
    // the 2.6-3.0 of LIGGGHTS's slow ramp, so fewer contacts to compute per step.
    for (int k = 11; k >= 1; --k) {
      sim->set_material(bench_spec(b, E / std::pow(10.0, k / 4.0)));
      advance(*sim, sim->time() + 0.00075 * tall, fmt::format("4/5 discharging at E/10^{:g}", k / 4.0), log, b.stop);
    }
    sim->set_material(stiff);
    log.info("bench: 4/5 at full stiffness, t = {:.4f} s: {:.3f} contacts per grain", sim->time(),
             contacts_per_grain(*sim));
    // 5. discharge for `warmup_time` at full stiffness, then on, 1 ms (x tall) at a time,
    // until the packing has stopped compacting: its contacts per grain rise by less than
    // 2 % over a stretch (at most 0.05 s, scaled)
    advance(*sim, sim->time() + b.warmup_time, "5/5 discharging at full stiffness", log, b.stop);
    const double limit = sim->time() + 0.05 * tall;
    for (double c = contacts_per_grain(*sim), prev = 0.0; c >= 1.02 * prev && sim->time() < limit;) {
      prev = c;
      advance(*sim, sim->time() + 0.001 * tall, "5/5 compacting at full stiffness", log, b.stop);
      c = contacts_per_grain(*sim);
      log.info("bench: 5/5 at t = {:.4f} s: {:.3f} contacts per grain (before: {:.3f})", sim->time(), c, prev);
    }
    log.info("bench: E = {:.3g} Pa, dt = {:.3g} s, largest speed {:.3g} m/s, {:.2f} contacts per grain", E, sim->dt(),
             sim->max_speed(), contacts_per_grain(*sim));
    log.info("bench: prepared in {:.0f} s ({} grains through)",
             std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), sim->counters().crossed);
    if (!cache.empty()) {
      std::filesystem::create_directories(cache.parent_path());
      io::write_checkpoint(cache.string(), Checkpoint{sim->state(), DriverState{}, to_toml(stiff)});
      log.info("bench: steady state cached in {}", cache.string());
    }
  }

  if (b.shuffle) {  // the order a long run's re-insertions leave the grains in
    std::vector<std::uint32_t> order(sim->particles().size());
    std::iota(order.begin(), order.end(), 0u);
    std::mt19937_64 rng(b.seed + 1);
    std::shuffle(order.begin(), order.end(), rng);
    sim->reorder(order);
  }
  if (b.sort_every > 0) sim->sort_grains();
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
  r.grains = static_cast<std::int64_t>(sim->particles().size());
  r.particle_steps_per_second = secs > 0 ? static_cast<double>(b.steps) * sim->particles().size() / secs : 0.0;
  r.grains_in_silo = sim->grains_above_aperture();
  r.prefetch = sim->prefetches();
  r.flow_rate_grains = (sim->counters().crossed - crossed0) / (b.steps * sim->dt());
  r.list_builds = sim->neighbor_list().builds() - builds0;
  r.neighbors_per_grain =
      sim->particles().size() ? double(sim->neighbor_list().entries()) / sim->particles().size() : 0;
  r.contacts_per_grain = contacts_per_grain(*sim);
  r.contacts_per_second = secs > 0 ? 0.5 * r.contacts_per_grain * sim->particles().size() * b.steps / secs : 0.0;
  r.snapshots = snaps;
  r.H_d = stiff.geometry.silo_radius_d;
  r.R_d = stiff.geometry.aperture_radius_d;
  return r;
}

// Long (~110 lines) on purpose: two timed experiments that share the material, the clock
// and the repeat-until-`seconds` loop; each is a few lines of set-up and one timed loop.
KernelBenchResult run_kernel_bench(const KernelBenchSpec& k) {
  // the cluster holds 4 L^3 grains for the nearest L
  const int L = std::max(2, static_cast<int>(std::lround(std::cbrt(static_cast<double>(k.cluster_grains) / 4.0))));
  const std::int64_t grains = 4LL * L * L * L;
  if (k.cluster_grains < 32 || grains > max_grains())
    throw std::invalid_argument("cluster_grains (--cluster) " + std::to_string(k.cluster_grains) +
                                ": must be in [32, " + std::to_string(max_grains()) +
                                "] (grains of the FCC cluster, 4 L^3 for the nearest L; the upper bound is this "
                                "machine's memory)");
  if (!(k.seconds > 0.0) || !std::isfinite(k.seconds))
    throw std::invalid_argument("seconds: must be finite and > 0 (timing per part)");
  const double seconds = k.seconds;
  using clock = std::chrono::steady_clock;
  BenchSpec b;
  const SimSpec s = bench_spec(b, 7.2e10);
  const auto law = std::get<contact::HertzMindlin>(pair_law(s));
  const double d = s.particles.diameter, r = 0.5 * d, dt = b.dt;
  const double m = 2500.0 * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  KernelBenchResult out;
  // passes per second: at least 16 passes, then until `seconds` of passes have passed (or
  // 4 x `seconds` of wall time, resets included); `reset` before each pass is not timed,
  // though what it writes is in cache when the pass starts
  auto time_passes = [&](auto&& reset, auto&& pass) {
    reset();
    pass();  // warm the cache
    std::int64_t passes = 0;
    double timed = 0;
    const auto t0 = clock::now();
    while (passes < 16 || (timed < seconds && std::chrono::duration<double>(clock::now() - t0).count() < 4 * seconds)) {
      reset();
      const auto a = clock::now();
      pass();
      timed += std::chrono::duration<double>(clock::now() - a).count();
      ++passes;
    }
    return static_cast<double>(passes) / timed;
  };

  // the law alone
  const std::size_t M = 4096;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<contact::ContactGeometry> geo(M);
  std::vector<Vec3> xi0(M), xi(M);
  for (std::size_t c = 0; c < M; ++c) {
    Vec3 n{u(rng), u(rng), u(rng)};
    n = n * (1.0 / norm(n));
    const double delta = 1e-7 * (1.0 + u(rng) * 0.9);  // ~ the overlaps of a 20,000-grain silo at 7.2e10 Pa
    geo[c] = {delta, n, Vec3{u(rng), u(rng), u(rng)} * 0.05, 0.5 * r, 0.5 * m};
    const Vec3 t = cross(n, Vec3{u(rng), u(rng), u(rng)});
    xi0[c] = t * (2e-8 / std::max(norm(t), 1e-30)) * (1.0 + u(rng));  // |xi| around the Coulomb limit
  }
  xi = xi0;
  double sink = 0;
  std::size_t slips = 0;
  for (std::size_t c = 0; c < M; ++c) {
    Vec3 x = xi0[c];
    const Vec3 F = law.force(geo[c], x, dt);
    const double Fn = std::fabs(dot(F, geo[c].n));
    slips += norm(F - dot(F, geo[c].n) * geo[c].n) >= 0.999999 * law.p.mu * Fn;
  }
  out.slip_fraction = static_cast<double>(slips) / M;
  const double law_passes = time_passes([&] { std::copy(xi0.begin(), xi0.end(), xi.begin()); },
                                        [&] {
                                          for (std::size_t c = 0; c < M; ++c) sink += law.force(geo[c], xi[c], dt).z;
                                        });
  out.law_contacts_per_second = law_passes * M;

  // the step's pair loop on a cluster: FCC, nearest neighbours 0.999 d apart; in cache
  // at the default 1,372 grains
  Particles p;
  const double a = 0.999 * d * std::sqrt(2.0);
  const Vec3 basis[4] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  std::int64_t id = 0;
  for (int i = 0; i < L; ++i)
    for (int j = 0; j < L; ++j)
      for (int k = 0; k < L; ++k)
        for (const Vec3& e : basis)
          p.add(id++, Vec3{(i + e.x) * a, (j + e.y) * a, (k + e.z) * a}, Vec3{u(rng), u(rng), u(rng)} * 0.05,
                Vec3{u(rng), u(rng), u(rng)} * 10.0, r, 2500.0);
  p.permute(morton_order(p, d, 3));  // as the step's grains are
  out.cluster_grains = static_cast<std::int64_t>(p.size());
  out.prefetch = out.cluster_grains >= k.prefetch_from;
  NeighborList list(1e-4 * d);
  list.build(p);
  out.pair_loop_contacts = static_cast<std::int64_t>(list.entries());
  std::vector<Vec3> h0(list.entries());
  for (std::size_t e = 0; e < h0.size(); ++e) h0[e] = xi0[e % M];
  auto reset_histories = [&] {
    for (std::size_t e = 0; e < h0.size(); ++e) list.history(static_cast<std::uint32_t>(e)) = h0[e];
  };
  const detail::DirectSink direct{p.fx.data(), p.fy.data(), p.fz.data(), p.tx.data(), p.ty.data(), p.tz.data()};
  const double loop_passes = time_passes(reset_histories, [&] {
    detail::pair_loop(law, p, list, dt, 0, p.size(), direct, out.prefetch, [](std::size_t, std::size_t) {});
  });
  out.pair_loop_contacts_per_second = loop_passes * static_cast<double>(list.entries());

  // the SIMD law alone over the cluster's contacts, batched once by the loop's own
  // distance tests (every entry should touch: touching_entries counts them); kept only for
  // a cluster of the default size or less, whose batches (~170 B a contact) stay in cache
  reset_histories();
  std::vector<std::unique_ptr<ContactBatch>> batches;
  const GrainSizes sizes = GrainSizes::of(p);  // one size, as the reference silo's: the step's kernels
  const bool law_alone = out.cluster_grains <= KernelBenchSpec{}.cluster_grains;
  std::uint32_t entry = 0;
  auto batch = std::make_unique<ContactBatch>();  // kept, or emptied for the next rows
  for (std::size_t row = 0; row < p.size();) {
    batch->n = 0;  // gather_touching appends
    row = list.gather_touching(p, row, entry, p.size(), *batch, sizes);
    out.touching_entries += static_cast<std::int64_t>(batch->n);
    if (law_alone && batch->n > 0) {
      batches.push_back(std::move(batch));
      batch = std::make_unique<ContactBatch>();
    }
  }
  if (law_alone) {
    const double simd_law_passes = time_passes([] {},
                                               [&] {
                                                 for (auto& cb : batches) {
                                                   hertz_mindlin_batch(law, p, list.histories(), *cb, dt, sizes);
                                                   sink += cb->fz[0];
                                                 }
                                               });
    out.simd_law_contacts_per_second = simd_law_passes * static_cast<double>(list.entries());
  }
  const double simd_loop_passes = time_passes(reset_histories, [&] {
    detail::batched_pair_loop(law, p, list, dt, 0, p.size(), direct, *batch, sizes, out.prefetch,
                              [](std::size_t, std::size_t) {});
  });
  out.simd_pair_loop_contacts_per_second = simd_loop_passes * static_cast<double>(list.entries());
  if (sink == 12345.678) out.slip_fraction += 0;  // keeps the law's results alive
  return out;
}

}  // namespace siloflow::sim
