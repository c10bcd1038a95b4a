#pragma once
// Synthetic runs with a known answer, for the analyzer's tests.
//
// The velocity field follows the size-scaling form exactly:
//   v_z(r, z; R) = v0(R) f(r/R_r, z/R_z),  v0(R) = -sqrt(g lambda (R + k2 d)),
//   f(x, y) = (1 - x^2)^nu (x < 1, else 0) * (1 - y / (2 lambda))^2 (y < 2 lambda, else 0),
// so f(0,0) = 1, f_z'(0,0) = -1/lambda, a_eff(0,0) = -g, and the radial profile
// at the aperture is (1 - x^2)^nu. Grains sit uniformly (independently in every
// snapshot) in the box |x| <= X, -dh/2 <= z <= Z (2D) or the cylinder r <= X (3D)
// with number density n (the field continues below z = 0 by the same formula),
// and the whole field of a snapshot may fluctuate together, v_true (1 + eps),
// eps ~ N(0, common) (the flow's common mode; the crossings follow it), and each has v_z = v_true + Gaussian noise of
// `noise * |v0|`. The crossings of each snapshot interval are Poisson with mean
// W dt / m, W = m n |v0| int f(x,0) dA (the flux the grains carry through the
// aperture row, so W from the crossings and W from the profiles share one
// truth): 2D W = m n |v0| 2 R_r B(nu), B = sqrt(pi) Gamma(nu+1) / (2 Gamma(nu+3/2));
// 3D W = m n |v0| pi R_r^2 / (nu + 1). C1 then follows from its definition.
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "siloflow/collector/accumulator.hpp"
#include "siloflow/collector/binning_spec.hpp"
#include "siloflow/proto/field_update.hpp"
#include "siloflow/proto/messages.hpp"
#include "siloflow/proto/run_stream.hpp"

namespace siloflow::analyzer::testing {

// splitmix64: fast, seeded, good enough for test noise
struct Rng {
  std::uint64_t s;
  // the state starts at a mixed seed: streams of nearby seeds must not be shifts of each other
  explicit Rng(std::uint64_t seed) : s(seed) { s = next() ^ 0x5851F42D4C957F2Dull; }
  std::uint64_t next() {
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return (next() >> 11) * 0x1.0p-53; }
  double normal() {  // Marsaglia's polar method
    if (has_spare) return has_spare = false, spare;
    double u, v, q;
    do { u = 2 * uniform() - 1, v = 2 * uniform() - 1, q = u * u + v * v; } while (q >= 1 || q == 0);
    const double m = std::sqrt(-2 * std::log(q) / q);
    spare = v * m, has_spare = true;
    return u * m;
  }
  long poisson(double mean) {  // normal approximation above 50, exact below
    if (mean > 50) return std::max(0L, std::lround(mean + std::sqrt(mean) * normal()));
    const double L = std::exp(-mean);
    long k = 0;
    for (double p = uniform(); p > L; p *= uniform()) ++k;
    return k;
  }
  bool has_spare = false;
  double spare = 0;
};

struct SyntheticStudy {
  int dim = 2;
  double d = 1e-3, rho = 2500, g = 9.81;
  double g_lambda = 48.7, k2 = 0.1, nu = 0.5;
  double n = 0.9;       // grains per d^2 (2D) or per d^3 (3D)
  double noise = 0.25;  // per-grain v_z noise / |v0|
  double common = 0.0;  // sd of the common fluctuation eps of each snapshot: v = v_true (1 + eps) + noise
  double dt = 0.01;     // s between snapshots
  int snapshots = 200;
  double lambda() const { return g_lambda / g; }
  double mass() const { return rho * std::numbers::pi * d * d * d / 6; }
  double v0(double R) const { return -std::sqrt(g_lambda * (R + k2 * d)); }
  double R_r(double R) const { return R - 0.5 * d; }
  double R_z(double R) const { return R + k2 * d; }
  double f(double x, double y) const {
    if (x >= 1 || y >= 2 * lambda()) return 0;
    const double q = 1 - y / (2 * lambda());
    return std::pow(1 - x * x, nu) * q * q;
  }
  double density() const { return dim == 2 ? n / (d * d) : n / (d * d * d); }
  double W(double R) const {
    const double base = mass() * density() * std::fabs(v0(R));
    if (dim == 2)
      return base * 2 * R_r(R) * std::sqrt(std::numbers::pi) * std::tgamma(nu + 1) / (2 * std::tgamma(nu + 1.5));
    return base * std::numbers::pi * R_r(R) * R_r(R) / (nu + 1);
  }
  double flow_rho() const { return dim == 3 ? rho : rho * 2.0 / 3.0 * d; }
  double C1() const {  // W(R) / (rho sqrt(g) R_r^(D-1) R_z^(1/2)), the same for every R
    const double R = 10 * d;
    return W(R) / (flow_rho() * std::sqrt(g) * std::pow(R_r(R), dim - 1) * std::sqrt(R_z(R)));
  }
  // the binned region: enough for the collapse grid (z/R_z <= 2 at k2 = 3)
  double X(double R) const { return 1.15 * R + d; }
  double Z(double R) const { return 2.2 * (R + 3 * d) + 2 * d; }

  proto::RunInfo info(double R, const std::string& id) const {
    proto::RunInfo i;
    i.run_id = id;
    i.source = "synthetic";
    i.dim = dim;
    i.d = d;
    i.aperture_radius = R;
    i.silo_radius = X(R);
    i.density = rho;
    i.gravity = g;
    i.dt = 1e-6;
    i.snapshot_every = static_cast<std::int64_t>(dt / 1e-6);
    i.snapshot_interval = dt;
    return i;
  }
  collector::BinningSpec binning(double R) const {
    collector::BinningSpec b;
    b.r_max_d = X(R) / d - 1;
    b.z_max_d = std::floor(Z(R) / d) - 1;
    b.transient_time = 0;
    b.field_every = 50;
    return b;
  }

  // Snapshot number s of the run at R (arrays in `snap`, header returned).
  struct Snap {
    std::vector<std::int64_t> id;
    std::vector<double> x, y, z, vz, zero;
    proto::SnapshotArrays arrays() const { return {id, x, y, z, zero, zero, vz, {}}; }
  };
  proto::SnapshotHeader snapshot(double R, int s, Rng& rng, Snap& out) const {
    const double Xr = X(R), Zt = Z(R), hz = (dim == 2 ? 0.75 : 0.5) * d;
    // 3D: uniform in the square |x|, |y| <= X, kept inside the cylinder r <= X
    const double vol = dim == 2 ? 2 * Xr * (Zt + hz) : 4 * Xr * Xr * (Zt + hz);
    const long N = rng.poisson(density() * vol);
    out.id.clear(), out.x.clear(), out.y.clear(), out.z.clear(), out.vz.clear();
    const double eps = common > 0 ? common * rng.normal() : 0.0;
    const double v0R = v0(R) * (1 + eps), a = std::fabs(v0(R)) * noise, iRr = 1 / R_r(R), iRz = 1 / R_z(R),
                 l2 = 2 * lambda();
    for (long i = 0; i < N; ++i) {
      const double x = Xr * (2 * rng.uniform() - 1), y = dim == 2 ? 0.0 : Xr * (2 * rng.uniform() - 1);
      const double r2 = x * x + y * y;
      if (dim == 3 && r2 > Xr * Xr) continue;
      const double z = -hz + (Zt + hz) * rng.uniform();
      const double xs2 = r2 * iRr * iRr, ys = z * iRz;
      double f = 0;
      if (xs2 < 1 && ys < l2) {
        const double q = 1 - ys / l2;
        f = (nu == 0.5 ? std::sqrt(1 - xs2) : std::pow(1 - xs2, nu)) * q * q;
      }
      out.id.push_back(static_cast<std::int64_t>(out.id.size()));
      out.x.push_back(x);
      out.y.push_back(y);
      out.z.push_back(z);
      out.vz.push_back(v0R * f + a * rng.normal());
    }
    out.zero.assign(out.z.size(), 0.0);
    proto::SnapshotHeader h;
    h.step = static_cast<std::int64_t>(s) * 10000;
    h.time = h.discharge_time = s * dt;
    h.count = out.z.size();
    if (s > 0) {
      h.crossed = rng.poisson(std::max(0.0, W(R) * (1 + eps) * dt / mass()));
      h.crossed_mass = h.crossed * mass();
    }
    return h;
  }

  // The collector's fields of one synthetic run (the real accumulator).
  proto::FieldUpdate fields(double R, std::uint64_t seed) const {
    const auto inf = info(R, "synthetic-R" + std::to_string(static_cast<int>(std::lround(R / d))));
    collector::RunAccumulator acc(binning(R), inf);
    Rng rng(seed);
    Snap snap;
    for (int s = 0; s < snapshots; ++s) {
      const auto h = snapshot(R, s, rng, snap);
      acc.add(static_cast<std::uint64_t>(s) + 1, h, snap.arrays());
    }
    return {inf, acc.fields(), true};
  }

  // Writes the run to a stream (run_start, snapshots, run_end), e.g. into a Recorder.
  void stream(double R, std::uint64_t seed, proto::Sink& sink) const {
    const auto inf = info(R, "synthetic-R" + std::to_string(static_cast<int>(std::lround(R / d))));
    proto::RunStream rs(sink, inf.run_id);
    rs.start(inf);
    Rng rng(seed);
    Snap snap;
    for (int s = 0; s < snapshots; ++s) {
      const auto h = snapshot(R, s, rng, snap);
      rs.snapshot(h, snap.arrays());
    }
    proto::RunEnd e;
    e.reason = "completed";
    rs.end(e);
  }
};

}  // namespace siloflow::analyzer::testing

namespace siloflow::analyzer::testing {

// Noise-free fields of the same study: every bin holds the exact field at its
// centre (no window averaging), errors `rel` of the value, W exact.
inline proto::FieldUpdate exact_update(const SyntheticStudy& st, double R, double rel = 1e-3) {
  proto::FieldUpdate u;
  u.run = st.info(R, "exact-R" + std::to_string(static_cast<int>(std::lround(R / st.d))));
  u.run_ended = true;
  auto& F = u.fields;
  F.run_id = u.run.run_id;
  F.dim = st.dim;
  const double s = 0.5 * st.d;
  for (double r = 0; r <= st.X(R) - st.d; r += s) F.r.push_back(r);
  for (double z = 0; z <= st.Z(R) - st.d; z += s) F.z.push_back(z);
  F.r_half = 0.5 * st.d;
  F.z_half = (st.dim == 2 ? 0.75 : 0.5) * st.d;
  const double v0 = st.v0(R), n = st.density();
  for (double z : F.z)
    for (double r : F.r) {
      const double v = v0 * st.f(r / st.R_r(R), z / st.R_z(R));
      F.vz_mean.push_back(v);
      F.vz_sem.push_back(rel * std::fabs(v0));
      F.density_mean.push_back(n);
      F.density_sem.push_back(rel * n);
      F.packing_mean.push_back(0.5);
      F.flux_mean.push_back(st.mass() * n * v);
      F.flux_sem.push_back(rel * st.mass() * n * std::fabs(v0));
      F.count.push_back(1000);
      F.snapshots_with_data.push_back(100);
    }
  F.snapshots_total = F.snapshots_used = 100;
  F.transient_done = true;
  F.averaged_time = 1;
  F.W = st.W(R);
  F.W_err = rel * F.W;
  F.crossed = 1000;
  F.batch_size = 6;
  F.batches = 16;
  return u;
}

}  // namespace siloflow::analyzer::testing
