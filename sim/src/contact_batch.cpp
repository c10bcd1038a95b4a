// The Hertz-Mindlin law over a batch of touching pairs in SIMD lanes (contact_batch.hpp):
// Highway compiles this file once per instruction set and dispatches at run time.
// Every line mirrors an expression of contact::HertzMindlin::force (hertz_mindlin.hpp)
// or of the scalar pair loop (forces.hpp) in the same order of operations; this file is
// compiled with -ffp-contract=off so no multiply and add fuse into one rounding.
#include "siloflow/sim/contact_batch.hpp"

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "src/contact_batch.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace siloflow::sim::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

std::int64_t KernelTarget() { return HWY_TARGET; }

void HertzMindlinBatch(const contact::HertzMindlin& law, const Particles& p, const Vec3* histories, ContactBatch& b,
                       double dt) {
  const hn::ScalableTag<double> d;
  const hn::RebindToSigned<decltype(d)> di;
  const hn::Rebind<std::int32_t, decltype(d)> d32;
  using V = hn::Vec<decltype(d)>;
  const std::size_t L = hn::Lanes(d);
  // the last lanes repeat the last pair (their results are not read)
  for (std::size_t c = b.n; c % L != 0; ++c) {
    b.i[c] = b.i[b.n - 1];
    b.j[c] = b.j[b.n - 1];
    b.k[c] = b.k[b.n - 1];
    b.dx[c] = b.dx[b.n - 1];
    b.dy[c] = b.dy[b.n - 1];
    b.dz[c] = b.dz[b.n - 1];
    b.d2[c] = b.d2[b.n - 1];
  }
  const double *rad = p.radius.data(), *mass = p.mass.data();
  const double *vx = p.vx.data(), *vy = p.vy.data(), *vz = p.vz.data();
  const double *wx = p.wx.data(), *wy = p.wy.data(), *wz = p.wz.data();
  const double* hist = &histories[0].x;  // Vec3 = three doubles: entry k at 3 k
  const V half = hn::Set(d, 0.5), one = hn::Set(d, 1.0), minus_one = hn::Set(d, -1.0), zero = hn::Zero(d);
  const V kn = hn::Set(d, law.kn_per_root), kt = hn::Set(d, law.kt_per_root);
  const V gn = hn::Set(d, law.gn_per_q), gt = hn::Set(d, law.gt_per_q), mu = hn::Set(d, law.p.mu);
  const V dtv = hn::Set(d, dt);
  // a x b, componentwise as vec3.hpp's cross
  auto cross = [](V ax, V ay, V az, V bx, V by, V bz, V& cx, V& cy, V& cz) {
    cx = hn::Sub(hn::Mul(ay, bz), hn::Mul(az, by));
    cy = hn::Sub(hn::Mul(az, bx), hn::Mul(ax, bz));
    cz = hn::Sub(hn::Mul(ax, by), hn::Mul(ay, bx));
  };
  auto dot = [](V ax, V ay, V az, V bx, V by, V bz) {
    return hn::Add(hn::Add(hn::Mul(ax, bx), hn::Mul(ay, by)), hn::Mul(az, bz));
  };
  for (std::size_t c = 0; c < b.n; c += L) {
    const auto ii = hn::PromoteTo(di, hn::LoadU(d32, b.i + c));
    const auto jj = hn::PromoteTo(di, hn::LoadU(d32, b.j + c));
    const auto k1 = hn::PromoteTo(di, hn::LoadU(d32, b.k + c));
    const auto k3 = hn::Add(k1, hn::Add(k1, k1));
    const V ri = hn::GatherIndex(d, rad, ii), rj = hn::GatherIndex(d, rad, jj);
    const V dx = hn::LoadU(d, b.dx + c), dy = hn::LoadU(d, b.dy + c), dz = hn::LoadU(d, b.dz + c);
    const V d2 = hn::LoadU(d, b.d2 + c);
    // the pair loop's geometry
    const V rsum = hn::Add(ri, rj);
    const V dist = hn::Sqrt(d2);
    const V delta = hn::Sub(rsum, dist);
    const V inv = hn::Div(one, dist);
    const V nx = hn::Mul(dx, inv), ny = hn::Mul(dy, inv), nz = hn::Mul(dz, inv);
    const V li = hn::Sub(ri, hn::Mul(half, delta)), lj = hn::Sub(rj, hn::Mul(half, delta));
    const V wsx = hn::Add(hn::Mul(li, hn::GatherIndex(d, wx, ii)), hn::Mul(lj, hn::GatherIndex(d, wx, jj)));
    const V wsy = hn::Add(hn::Mul(li, hn::GatherIndex(d, wy, ii)), hn::Mul(lj, hn::GatherIndex(d, wy, jj)));
    const V wsz = hn::Add(hn::Mul(li, hn::GatherIndex(d, wz, ii)), hn::Mul(lj, hn::GatherIndex(d, wz, jj)));
    V cx, cy, cz;
    cross(wsx, wsy, wsz, nx, ny, nz, cx, cy, cz);
    const V vrx = hn::Sub(hn::Sub(hn::GatherIndex(d, vx, ii), hn::GatherIndex(d, vx, jj)), cx);
    const V vry = hn::Sub(hn::Sub(hn::GatherIndex(d, vy, ii), hn::GatherIndex(d, vy, jj)), cy);
    const V vrz = hn::Sub(hn::Sub(hn::GatherIndex(d, vz, ii), hn::GatherIndex(d, vz, jj)), cz);
    const V R_eff = hn::Div(hn::Mul(ri, rj), rsum);
    const V mi = hn::GatherIndex(d, mass, ii), mj = hn::GatherIndex(d, mass, jj);
    const V m_eff = hn::Div(hn::Mul(mi, mj), hn::Add(mi, mj));
    // HertzMindlin::force
    const V sqrt_Rd = hn::Sqrt(hn::Mul(R_eff, delta));
    const V k_n = hn::Mul(kn, sqrt_Rd);
    const V k_t = hn::Mul(kt, sqrt_Rd);
    const V q = hn::Sqrt(hn::Mul(sqrt_Rd, m_eff));
    const V gamma_n = hn::Mul(gn, q);
    const V gamma_t = hn::Mul(gt, q);
    const V v_n = dot(vrx, vry, vrz, nx, ny, nz);
    const V F_n = hn::Sub(hn::Mul(k_n, delta), hn::Mul(gamma_n, v_n));
    const V vtx = hn::Sub(vrx, hn::Mul(nx, v_n)), vty = hn::Sub(vry, hn::Mul(ny, v_n)),
            vtz = hn::Sub(vrz, hn::Mul(nz, v_n));
    V xx = hn::GatherIndex(d, hist, k3), xy = hn::GatherIndex(d, hist + 1, k3), xz = hn::GatherIndex(d, hist + 2, k3);
    // rotate the history into the tangent plane, keeping its length
    const V xi2 = dot(xx, xy, xz, xx, xy, xz);
    const V xn = dot(xx, xy, xz, nx, ny, nz);
    const V px = hn::Sub(xx, hn::Mul(nx, xn)), py = hn::Sub(xy, hn::Mul(ny, xn)), pz = hn::Sub(xz, hn::Mul(nz, xn));
    const V p2 = dot(px, py, pz, px, py, pz);
    const V s = hn::Sqrt(hn::Div(xi2, p2));
    const auto rotate = hn::Gt(xi2, zero), keep = hn::Gt(p2, zero);
    xx = hn::IfThenElse(rotate, hn::IfThenElseZero(keep, hn::Mul(px, s)), xx);
    xy = hn::IfThenElse(rotate, hn::IfThenElseZero(keep, hn::Mul(py, s)), xy);
    xz = hn::IfThenElse(rotate, hn::IfThenElseZero(keep, hn::Mul(pz, s)), xz);
    xx = hn::Add(xx, hn::Mul(vtx, dtv));
    xy = hn::Add(xy, hn::Mul(vty, dtv));
    xz = hn::Add(xz, hn::Mul(vtz, dtv));
    const V mkt = hn::Neg(k_t);
    V ftx = hn::Mul(xx, mkt), fty = hn::Mul(xy, mkt), ftz = hn::Mul(xz, mkt);
    const V Ft_spring2 = hn::Mul(hn::Mul(k_t, k_t), dot(xx, xy, xz, xx, xy, xz));
    const V Ft_max = hn::Mul(mu, hn::Abs(F_n));
    const auto slip = hn::Gt(Ft_spring2, hn::Mul(Ft_max, Ft_max));
    // slip: F_t scaled to the Coulomb limit, the history to match
    const V scale = hn::Div(Ft_max, hn::Sqrt(Ft_spring2));
    const V back = hn::Div(minus_one, k_t);
    const V sx = hn::Mul(ftx, scale), sy = hn::Mul(fty, scale), sz = hn::Mul(ftz, scale);
    xx = hn::IfThenElse(slip, hn::Mul(sx, back), xx);
    xy = hn::IfThenElse(slip, hn::Mul(sy, back), xy);
    xz = hn::IfThenElse(slip, hn::Mul(sz, back), xz);
    ftx = hn::IfThenElse(slip, sx, hn::Sub(ftx, hn::Mul(vtx, gamma_t)));
    fty = hn::IfThenElse(slip, sy, hn::Sub(fty, hn::Mul(vty, gamma_t)));
    ftz = hn::IfThenElse(slip, sz, hn::Sub(ftz, hn::Mul(vtz, gamma_t)));
    const V fx = hn::Add(hn::Mul(nx, F_n), ftx), fy = hn::Add(hn::Mul(ny, F_n), fty),
            fz = hn::Add(hn::Mul(nz, F_n), ftz);
    // torques -r'_i (n x F) on i, -r'_j (n x F) on j
    V ux, uy, uz;
    cross(nx, ny, nz, fx, fy, fz, ux, uy, uz);
    const V mli = hn::Neg(li), mlj = hn::Neg(lj);
    hn::Store(fx, d, b.fx + c);
    hn::Store(fy, d, b.fy + c);
    hn::Store(fz, d, b.fz + c);
    hn::Store(hn::Mul(ux, mli), d, b.tix + c);
    hn::Store(hn::Mul(uy, mli), d, b.tiy + c);
    hn::Store(hn::Mul(uz, mli), d, b.tiz + c);
    hn::Store(hn::Mul(ux, mlj), d, b.tjx + c);
    hn::Store(hn::Mul(uy, mlj), d, b.tjy + c);
    hn::Store(hn::Mul(uz, mlj), d, b.tjz + c);
    hn::Store(xx, d, b.xix + c);
    hn::Store(xy, d, b.xiy + c);
    hn::Store(xz, d, b.xiz + c);
  }
}

}  // namespace siloflow::sim::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace siloflow::sim {

HWY_EXPORT(HertzMindlinBatch);
HWY_EXPORT(KernelTarget);

void hertz_mindlin_batch(const contact::HertzMindlin& law, const Particles& p, const Vec3* histories, ContactBatch& b,
                         double dt) {
  if (b.n == 0) return;
  HWY_DYNAMIC_DISPATCH(HertzMindlinBatch)(law, p, histories, b, dt);
}

const char* contact_kernel_target() { return hwy::TargetName(HWY_DYNAMIC_DISPATCH(KernelTarget)()); }

std::vector<std::int64_t> contact_kernel_targets() { return hwy::SupportedAndGeneratedTargets(); }

const char* contact_kernel_target_name(std::int64_t target) { return hwy::TargetName(target); }

void force_contact_kernel_target(std::int64_t target) { hwy::SetSupportedTargetsForTest(target); }

}  // namespace siloflow::sim
#endif
