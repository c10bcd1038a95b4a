#include "siloflow/sim/simulation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <variant>

#include "siloflow/sim/contact/damping.hpp"
#include "siloflow/sim/morton.hpp"
#include "siloflow/sim/threads.hpp"
#ifdef _OPENMP
#include <omp.h>
#endif

namespace siloflow::sim {
namespace {

contact::Law make_law(const SimSpec& s, const contact::Material& other, double e, double mu, double mu_r) {
  const auto pm = contact::mix(s.material.particle, other, e, mu, mu_r);
  const double eta = contact::find_damping_model(s.material.damping).eta_from_restitution(e);
  return contact::find_law_model(s.contact.law).make({pm, eta, eta});
}

int resolve_threads(int requested) {
#ifdef _OPENMP
  return requested > 0 ? requested : omp_get_max_threads();
#else
  (void)requested;
  return 1;
#endif
}

}  // namespace

contact::Law pair_law(const SimSpec& s) {
  return make_law(s, s.material.particle, s.material.restitution, s.material.friction, s.material.rolling_friction);
}
contact::Law wall_law(const SimSpec& s) {
  return make_law(s, s.material.wall, s.material.wall_restitution, s.material.wall_friction,
                  s.material.wall_rolling_friction);
}

Simulation::Simulation(const SimSpec& spec, Particles grains, bool aperture_open)
    : spec_(spec),
      p_(std::move(grains)),
      pair_law_(pair_law(spec)),
      wall_law_(wall_law(spec)),
      list_(spec.run.skin_d * spec.particles.diameter),
      rng_(spec.run.seed),
      dt_(time_step(spec)),
      g_(spec.run.gravity),
      threads_(resolve_threads(spec.run.threads)),
      quasi2d_(spec.geometry.dim == 2),
      reinsert_(spec.run.reinsert),
      z_exit_(-spec.run.exit_depth_d * spec.particles.diameter) {
  walls_ = Walls::of(spec, aperture_open);
  if (p_.size() > std::numeric_limits<std::uint32_t>::max() / 2)
    throw std::invalid_argument("particles.count: too many grains for 32-bit neighbour indices");
  if (quasi2d_) {
    for (std::size_t i = 0; i < p_.size(); ++i) {
      if (p_.y[i] != 0.0 || p_.vy[i] != 0.0 || p_.wx[i] != 0.0 || p_.wz[i] != 0.0)
        throw std::invalid_argument("geometry.dim = 2: grain " + std::to_string(p_.id[i]) +
                                    " has y, vy, wx or wz != 0 (quasi-2D needs them all 0)");
    }
  }
  wall_xi_.assign(Walls::kSlots * p_.size(), Vec3{});
  fresh_.assign(p_.size(), 0);
  refresh_inverses();
  opened_.assign(threads_, StepOpened{});
  list_.build(p_, {}, threads_);
  refresh_near_wall();
  compute_forces(/*zeroed=*/false, /*kick=*/false);
}

void Simulation::set_material(const SimSpec& s) {
  spec_.material = s.material;
  spec_.run.dt = s.run.dt;
  pair_law_ = pair_law(spec_);
  wall_law_ = wall_law(spec_);
  dt_ = time_step(spec_);
}

void Simulation::sort_grains() {
  if (p_.size() < 2) return;
  reorder(morton_order(p_, spec_.particles.diameter, spec_.geometry.dim));
}

void Simulation::reorder(const std::vector<std::uint32_t>& old_of_new) {
  const std::size_t n = p_.size();
  if (old_of_new.size() != n) throw std::invalid_argument("reorder: the permutation has the wrong size");
  const auto new_of_old = inverse_permutation(old_of_new);
  p_.permute(old_of_new);
  list_.permute(new_of_old);
  apply_order(wall_xi_, old_of_new, Walls::kSlots);
  apply_order(fresh_, old_of_new);
  apply_order(near_wall_, old_of_new);  // the flags move with their grains: still valid
  refresh_inverses();
}

void Simulation::refresh_near_wall() {
  const std::size_t n = p_.size();
  near_wall_.assign(n, 0);
  const double margin = list_.skin();
  for (std::size_t i = 0; i < n; ++i) {
    near_wall_[i] = walls_.near(p_.position(i), p_.radius[i], margin);
    if (!near_wall_[i])
      for (int s = 0; s < Walls::kSlots; ++s) wall_xi_[Walls::kSlots * i + s] = Vec3{};
  }
}

void Simulation::refresh_inverses() {
  inv_mass_.resize(p_.size());
  inv_inertia_.resize(p_.size());
  for (std::size_t i = 0; i < p_.size(); ++i) {
    inv_mass_[i] = 1.0 / p_.mass[i];
    inv_inertia_[i] = 1.0 / p_.inertia[i];
  }
  sizes_ = GrainSizes::of(p_);
}

void Simulation::compute_forces(bool zeroed, bool kick) {
  const std::size_t n = p_.size();
  if (!zeroed) {
#pragma omp parallel for schedule(static) num_threads(threads_)
    for (std::size_t i = 0; i < n; ++i) {
      p_.fx[i] = p_.fy[i] = p_.fz[i] = 0.0;
      p_.tx[i] = p_.ty[i] = p_.tz[i] = 0.0;
    }
  }
  const double h = 0.5 * dt_, g = g_;
  const bool q2 = quasi2d_;
  // one dispatch per step: the loops are compiled for each law
  std::visit(
      [&](const auto& pair) {
        const auto& wall = std::get<std::decay_t<decltype(pair)>>(wall_law_);
        const std::uint8_t* near = near_wall_.data();
        // per range of grains once their pair forces are complete: walls (only grains near
        // one), then the kick (in SIMD lanes with run.simd)
        add_pair_forces(
            pair, p_, list_, dt_, buffers_, threads_,
            [&](std::size_t a, std::size_t b) {
              for (std::size_t i = a; i < b; ++i)
                if (near[i]) add_wall_force(wall, walls_, p_, wall_xi_, dt_, i);
              if (!kick) return;
              if (spec_.run.simd)
                half_kick_range(p_, inv_mass_.data(), inv_inertia_.data(), a, b, h, g, q2);
              else
                for (std::size_t i = a; i < b; ++i) half_kick(i, h, g, q2);
            },
            spec_.run.simd, sizes_, prefetches());
      },
      pair_law_);
}

// h, g and q2 by value: locals the compiler keeps in registers (a member read after
// each store to a double array would be read again: doubles may alias)
inline void Simulation::half_kick(std::size_t i, double h, double g, bool q2) {
  const double im = inv_mass_[i];
  const double iI = inv_inertia_[i];
  p_.vx[i] += h * p_.fx[i] * im;
  p_.vz[i] += h * (p_.fz[i] * im - g);
  p_.wy[i] += h * p_.ty[i] * iI;
  if (!q2) {
    p_.vy[i] += h * p_.fy[i] * im;
    p_.wx[i] += h * p_.tx[i] * iI;
    p_.wz[i] += h * p_.tz[i] * iI;
  }
}

// One parallel pass before the forces (kick, drift, zeroing, crossings, and the two
// tests that used to be passes of their own: has a grain moved skin/2 since the list
// was built, has one fallen below the exit), the list build when needed, and one pass
// of forces that ends each grain with its closing kick.
void Simulation::step() {
  const std::size_t n = p_.size();
  const double h = 0.5 * dt_;
  const double dt = dt_;
  const double g = g_;
  const bool q2 = quasi2d_;
  const double z_exit = z_exit_;
  const double lim2 = 0.25 * list_.skin() * list_.skin();
  const bool built = list_.builds() > 0 && list_.x0().size() == n;
  const double *x0 = list_.x0().data(), *y0 = list_.y0().data(), *z0 = list_.z0().data();
  bool moved = !built, below = false;
  std::fill(opened_.begin(), opened_.end(), StepOpened{});  // a thread the runtime withheld adds nothing
  if (spec_.run.simd) {                                     // the same in SIMD lanes (contact_batch.hpp), bit for bit
    const StepOpening o{h, dt, g, z_exit, lim2, q2, built ? x0 : nullptr, built ? y0 : nullptr, built ? z0 : nullptr};
#pragma omp parallel num_threads(threads_)
    {
      // the grains of thread t as `omp for schedule(static)` splits them (the scalar loop below)
      const auto t = static_cast<std::size_t>(thread_index());
      const auto [lo, hi] = static_range(n, t, static_cast<std::size_t>(team_size()));
      opened_[t] = open_step(p_, inv_mass_.data(), inv_inertia_.data(), lo, hi, o);
    }
  } else {
#pragma omp parallel num_threads(threads_)
    {
      const int t = thread_index();
      StepOpened mine;
#pragma omp for schedule(static)
      for (std::size_t i = 0; i < n; ++i) {
        half_kick(i, h, g, q2);
        if (!q2) p_.y[i] += dt * p_.vy[i];
        // the old forces are spent: zero them for this step's accumulation
        p_.fx[i] = p_.fy[i] = p_.fz[i] = 0.0;
        p_.tx[i] = p_.ty[i] = p_.tz[i] = 0.0;
        p_.x[i] += dt * p_.vx[i];
        const double z_old = p_.z[i];
        p_.z[i] += dt * p_.vz[i];
        if (z_old >= 0.0 && p_.z[i] < 0.0) {
          ++mine.crossed;
          mine.crossed_mass += p_.mass[i];
        } else if (z_old < 0.0 && p_.z[i] >= 0.0) {
          --mine.crossed;
          mine.crossed_mass -= p_.mass[i];
        }
        mine.below = mine.below || p_.z[i] < z_exit;
        if (built) {
          const double dx = p_.x[i] - x0[i], dy = p_.y[i] - y0[i], dz = p_.z[i] - z0[i];
          mine.moved = mine.moved || dx * dx + dy * dy + dz * dz > lim2;
        }
      }
      opened_[t] = mine;
    }
  }
  for (int t = 0; t < threads_; ++t) {  // in thread order: the crossed mass sums the same every run
    counters_.crossed += opened_[t].crossed;
    counters_.crossed_mass += opened_[t].crossed_mass;
    below = below || opened_[t].below;
    moved = moved || opened_[t].moved;
  }
  time_ += dt_;
  ++step_;

  if (walls_.kind == GeometryKind::silo && below) exit_and_reinsert();
  // a drained grain's removal keeps the list valid (compact); its move may still ask for a build
  if (any_fresh_ || moved) {
    list_.build(p_, any_fresh_ ? std::span<const std::uint8_t>(fresh_) : std::span<const std::uint8_t>(), threads_);
    if (any_fresh_) std::fill(fresh_.begin(), fresh_.end(), 0);
    any_fresh_ = false;
    if (spec_.run.sort_every > 0 && list_.builds() % spec_.run.sort_every == 0) sort_grains();
    refresh_near_wall();
  }
  compute_forces(/*zeroed=*/true, /*kick=*/true);
}

double Simulation::top_of_packing() const {
  // the highest grain that touches another grain or a wall: grains still falling
  // after their re-insertion are not part of the packing (counting them made each
  // new grain start above the last one, a column of rain rising without bound)
  const std::size_t n = p_.size();
  std::vector<std::uint8_t> touching(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::uint32_t k = list_.begin(i); k < list_.end(i); ++k) {
      const std::uint32_t j = list_.partner(k);
      const double dx = p_.x[i] - p_.x[j], dy = p_.y[i] - p_.y[j], dz = p_.z[i] - p_.z[j];
      const double c = p_.radius[i] + p_.radius[j];
      if (dx * dx + dy * dy + dz * dz < c * c) touching[i] = touching[j] = 1;
    }
    if (!touching[i])
      walls_.for_each_contact(p_.position(i), p_.radius[i], [&](int, double, const Vec3&) { touching[i] = 1; });
  }
  double top = 0.0;
  for (std::size_t i = 0; i < n; ++i)
    if (touching[i] && p_.z[i] > top) top = p_.z[i];
  return top;
}

// Long (~100 lines) on purpose: the hot path of every step when grains leave; one pass finds
// them, the placement loop shares the candidate cells and the RNG draw order that checkpoints
// and restarts must reproduce bit for bit.
void Simulation::exit_and_reinsert() {
  const std::size_t n = p_.size();
  bool any = false;
  for (std::size_t i = 0; i < n; ++i)
    if (p_.z[i] < z_exit_) {
      any = true;
      break;
    }
  if (!any) return;
  const double d = spec_.particles.diameter;
  double r_max = 0.0;
  for (double r : p_.radius) r_max = std::max(r_max, r);
  if (reinsert_ && insert_z_ < 0) insert_z_ = top_of_packing();
  const double top = insert_z_;
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  if (!reinsert_) {
    // drained: remove the grains that left (arrays compacted, history kept)
    std::vector<std::uint8_t> keep(n);
    for (std::size_t i = 0; i < n; ++i) {
      keep[i] = p_.z[i] >= z_exit_;
      counters_.left += !keep[i];
    }
    p_.compact(keep);
    list_.compact(keep);
    std::size_t w = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (!keep[i]) continue;
      for (int s = 0; s < Walls::kSlots; ++s) wall_xi_[Walls::kSlots * w + s] = wall_xi_[Walls::kSlots * i + s];
      fresh_[w++] = fresh_[i];
    }
    wall_xi_.resize(Walls::kSlots * w);
    fresh_.resize(w);
    refresh_inverses();
    refresh_near_wall();
    return;
  }
  // One pass over the grains. Only grains near or above the top can touch a new grain
  // (placed at least r_max above it): gather them, and add each grain placed here. The
  // packing's top layer (centres 2-6 d below the insertion height) sets the speed the
  // grains put back start with: they join it as it sinks (summed in index order: the same
  // on any thread count, and after a restart).
  std::vector<std::size_t> near;
  double vz_sum = 0.0;
  std::size_t in_layer = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const double z = p_.z[j];
    if (z >= top - 2.0 * r_max) near.push_back(j);
    if (z >= top - 6.0 * d && z <= top - 2.0 * d && z >= z_exit_) {
      vz_sum += p_.vz[j];
      ++in_layer;
    }
  }
  reinsert_vz_ = in_layer > 0 ? std::min(0.0, vz_sum / static_cast<double>(in_layer)) : 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    if (p_.z[i] >= z_exit_) continue;
    ++counters_.left;
    const double r = p_.radius[i];
    const double span = walls_.H - r;
    bool placed = false;
    for (int attempt = 0; attempt < 400 && !placed; ++attempt) {
      // rise by a diameter every 50 failed attempts
      const double zc = top + r_max + d * (attempt / 50) + u01(rng_) * d;
      double xc, yc = 0.0;
      if (quasi2d_) {
        xc = (2.0 * u01(rng_) - 1.0) * span;
      } else {
        const double rr = span * std::sqrt(u01(rng_));
        const double ph = 2.0 * std::numbers::pi * u01(rng_);
        xc = rr * std::cos(ph);
        yc = rr * std::sin(ph);
      }
      bool free = true;
      for (std::size_t k = 0; k < near.size() && free; ++k) {
        const std::size_t j = near[k];
        if (j == i || std::fabs(p_.z[j] - zc) > r + r_max) continue;
        const double dx = p_.x[j] - xc, dy = p_.y[j] - yc, dz = p_.z[j] - zc;
        const double c = r + p_.radius[j];
        free = dx * dx + dy * dy + dz * dz >= c * c;
      }
      if (free) {
        p_.x[i] = xc;
        p_.y[i] = yc;
        p_.z[i] = zc;
        placed = true;
        near.push_back(i);
      }
    }
    if (!placed) {
      ++counters_.reinsert_failed;
      continue;  // stays below the exit; tried again next step
    }
    p_.vx[i] = p_.vy[i] = 0.0;
    p_.vz[i] = reinsert_vz_;
    p_.wx[i] = p_.wy[i] = p_.wz[i] = 0.0;
    for (int s = 0; s < Walls::kSlots; ++s) wall_xi_[Walls::kSlots * i + s] = Vec3{};
    fresh_[i] = 1;
    any_fresh_ = true;
    ++counters_.reinserted;
  }
}

double Simulation::kinetic_energy() const {
  double e = 0.0;
  for (std::size_t i = 0; i < p_.size(); ++i) {
    const Vec3 v = p_.velocity(i), w = p_.omega(i);
    e += 0.5 * p_.mass[i] * dot(v, v) + 0.5 * p_.inertia[i] * dot(w, w);
  }
  return e;
}

double Simulation::potential_energy() const {
  double e = 0.0;
  for (std::size_t i = 0; i < p_.size(); ++i) e += p_.mass[i] * g_ * p_.z[i];
  return e;
}

double Simulation::elastic_energy() const {
  double e = 0.0;
  for (std::size_t i = 0; i < p_.size(); ++i) {
    for (std::uint32_t k = list_.begin(i); k < list_.end(i); ++k) {
      const std::uint32_t j = list_.partner(k);
      const double dist = norm(p_.position(i) - p_.position(j));
      const double delta = p_.radius[i] + p_.radius[j] - dist;
      const double R_eff = p_.radius[i] * p_.radius[j] / (p_.radius[i] + p_.radius[j]);
      if (delta > 0.0) e += std::visit([&](const auto& law) { return law.elastic_energy(delta, R_eff); }, pair_law_);
    }
    walls_.for_each_contact(p_.position(i), p_.radius[i], [&](int, double delta, const Vec3&) {
      e += std::visit([&](const auto& law) { return law.elastic_energy(delta, p_.radius[i]); }, wall_law_);
    });
  }
  return e;
}

double Simulation::max_speed() const {
  double v2 = 0.0;
  for (std::size_t i = 0; i < p_.size(); ++i) v2 = std::max(v2, dot(p_.velocity(i), p_.velocity(i)));
  return std::sqrt(v2);
}

std::int64_t Simulation::grains_above_aperture() const {
  std::int64_t c = 0;
  for (double z : p_.z) c += z > 0.0;
  return c;
}

Simulation::State Simulation::state() const {
  std::ostringstream rng;
  rng << rng_;
  return State{p_,    wall_xi_,  list_.state(),        rng.str(), time_,
               step_, counters_, walls_.aperture_open, reinsert_, insert_z_};
}

void Simulation::restore(State s) {
  if (s.wall_xi.size() != Walls::kSlots * s.grains.size())
    throw std::invalid_argument("checkpoint: wall history has the wrong size");
  p_ = std::move(s.grains);
  wall_xi_ = std::move(s.wall_xi);
  list_.restore(std::move(s.list));
  std::istringstream rng(s.rng);
  rng >> rng_;
  time_ = s.time;
  step_ = s.step;
  counters_ = s.counters;
  walls_.aperture_open = s.aperture_open;
  reinsert_ = s.reinsert;
  insert_z_ = s.insert_z;
  fresh_.assign(p_.size(), 0);
  any_fresh_ = false;
  refresh_inverses();
  refresh_near_wall();
}

}  // namespace siloflow::sim
