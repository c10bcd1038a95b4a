// The Hertz-Mindlin law over a batch of touching pairs in SIMD lanes (contact_batch.hpp):
// Highway compiles this file once per instruction set and dispatches at run time.
// Every line mirrors an expression of contact::HertzMindlin::force (hertz_mindlin.hpp)
// or of the scalar pair loop (forces.hpp) in the same order of operations; this file is
// compiled with -ffp-contract=off so no multiply and add fuse into one rounding.
#include "siloflow/sim/contact_batch.hpp"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <type_traits>

// The instruction sets compiled (x86-64; elsewhere the baseline only). Dispatch is
// ours (below), not libhwy's: the library's start-up code reads the time-stamp counter
// with an instruction valgrind cannot run, which would end callgrind profiling.
#if defined(__x86_64__)
#ifndef HWY_TARGETS
#define HWY_TARGETS (HWY_AVX3 | HWY_AVX2 | HWY_SSE4 | HWY_SCALAR)
#endif
#endif
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "src/contact_batch.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace siloflow::sim::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// The lanes of v where m is set, moved to the front. Highway 1.0.3's Compress of 64-bit
// lanes on AVX-512 and AVX2 rebuilds its permutation table on the stack at every call
// (GCC copies the local constexpr array: 2 KB, 3x slower than the scalar loop), so:
// AVX-512's vcompress instruction, and on AVX2 a permutation from a table built once.
#if HWY_TARGET == HWY_AVX2
struct Compress4Table {
  alignas(32) std::int32_t idx[16][8];  // for each 4-lane mask: the 32-bit halves of the set lanes first
  constexpr Compress4Table() : idx{} {
    for (int m = 0; m < 16; ++m) {
      int out = 0;
      for (int pass = 0; pass < 2; ++pass)
        for (int q = 0; q < 4; ++q)
          if (((m >> q) & 1) == (pass == 0 ? 1 : 0)) {
            idx[m][2 * out] = 2 * q;
            idx[m][2 * out + 1] = 2 * q + 1;
            ++out;
          }
    }
  }
};
inline constexpr Compress4Table kCompress4{};
#endif
template <class V, class M> HWY_INLINE V compress(V v, M m) {
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
  if constexpr (std::is_same_v<hn::TFromV<V>, double>)
    return V{_mm512_maskz_compress_pd(m.raw, v.raw)};
  else
    return V{_mm512_maskz_compress_epi64(m.raw, v.raw)};
#elif HWY_TARGET == HWY_AVX2
  if constexpr (std::is_same_v<hn::TFromV<V>, double>) {
    const int bits = _mm256_movemask_pd(m.raw);
    const __m256i idx = _mm256_load_si256(reinterpret_cast<const __m256i*>(kCompress4.idx[bits]));
    return V{_mm256_castsi256_pd(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(v.raw), idx))};
  } else {
    const int bits = _mm256_movemask_pd(_mm256_castsi256_pd(m.raw));
    const __m256i idx = _mm256_load_si256(reinterpret_cast<const __m256i*>(kCompress4.idx[bits]));
    return V{_mm256_permutevar8x32_epi32(v.raw, idx)};
  }
#else
  return hn::Compress(v, m);
#endif
}

template <bool kUniform>
std::size_t GatherTouchingOf(const Particles& p, const ListRows& rows, std::size_t i, std::uint32_t& k_io,
                             std::size_t hi, ContactBatch& b, double radius) {
  const hn::ScalableTag<double> d;
  const hn::RebindToSigned<decltype(d)> di;
  const hn::Rebind<std::int32_t, decltype(d)> d32;
  using V = hn::Vec<decltype(d)>;
  const std::size_t L = hn::Lanes(d);
  const double *x = p.x.data(), *y = p.y.data(), *z = p.z.data(), *rad = p.radius.data();
  const std::uint32_t* off = rows.offsets;
  std::size_t n = b.n;
  std::uint32_t k = k_io;
  alignas(64) std::int32_t tail[16] = {};  // the last entries of the list, padded with grain 0 (L <= 8)
  // 0, 1, 2, ...: made once (Highway 1.0.3's Iota of 64-bit lanes stores the lanes one by one
  // and loads them back as a vector, a stalled store forwarding in every chunk: a quarter
  // of the distance tests' time when made per chunk)
  const auto lane = hn::Iota(di, 0);
  // A vector holds the next L entries of the list: the rest of row i and, when that is
  // shorter, the first entries of the next row with any (rows hold ~4.4 entries, so a
  // vector per row left half the lanes idle). Rows lie one after another in the list.
  while (i < hi) {
    const std::uint32_t kend = off[i + 1];
    if (k >= kend) {
      ++i;
      continue;
    }
    if (n + L > ContactBatch::kCapacity) break;
    const std::size_t in_row = std::min<std::size_t>(L, kend - k);
    std::size_t next = i, cnt = in_row;
    if (in_row < L) {
      std::size_t r = i + 1;
      while (r < hi && off[r + 1] == kend) ++r;  // empty rows
      if (r < hi) next = r, cnt = std::min<std::size_t>(L, off[r + 1] - k);
    }
    const auto first = hn::FirstN(d, in_row);  // the lanes of row i; the others row `next`'s
    const V xo = hn::IfThenElse(first, hn::Set(d, x[i]), hn::Set(d, x[next]));
    const V yo = hn::IfThenElse(first, hn::Set(d, y[i]), hn::Set(d, y[next]));
    const V zo = hn::IfThenElse(first, hn::Set(d, z[i]), hn::Set(d, z[next]));
    const V ro = kUniform ? hn::Set(d, radius) : hn::IfThenElse(first, hn::Set(d, rad[i]), hn::Set(d, rad[next]));
    const auto owner = hn::IfThenElse(hn::RebindMask(di, first), hn::Set(di, static_cast<std::int64_t>(i)),
                                      hn::Set(di, static_cast<std::int64_t>(next)));
    const auto valid = hn::FirstN(d, cnt);
    const std::int32_t* src = reinterpret_cast<const std::int32_t*>(rows.partner + k);
    if (k + L > rows.entries) {  // a load of L entries would run past the list's end
      for (std::size_t q = 0; q < L; ++q) tail[q] = q < cnt ? src[q] : 0;
      src = tail;
    }
    const auto jj = hn::IfThenElseZero(hn::RebindMask(di, valid), hn::PromoteTo(di, hn::LoadU(d32, src)));
    const V dx = hn::Sub(xo, hn::GatherIndex(d, x, jj));
    const V dy = hn::Sub(yo, hn::GatherIndex(d, y, jj));
    const V dz = hn::Sub(zo, hn::GatherIndex(d, z, jj));
    const V rsum = hn::Add(ro, kUniform ? ro : hn::GatherIndex(d, rad, jj));
    const V d2 = hn::Add(hn::Add(hn::Mul(dx, dx), hn::Mul(dy, dy)), hn::Mul(dz, dz));
    const auto touch = hn::And(hn::Lt(d2, hn::Mul(rsum, rsum)), valid);
    // entries that stopped touching while their history may be nonzero: the rare case
    std::uint8_t bits[8] = {};
    hn::StoreMaskBits(d, touch, bits);
    std::uint32_t held = 0;
    if (k + 8 <= rows.entries) {  // the flags (0 or 1) of 8 entries at once: byte q becomes bit q
      std::uint64_t flags;
      std::memcpy(&flags, rows.held + k, sizeof flags);
      held = static_cast<std::uint32_t>((flags * 0x0102040810204080ull) >> 56) & ((1u << cnt) - 1u);
    } else {
      for (std::size_t q = 0; q < cnt; ++q) held |= static_cast<std::uint32_t>(rows.held[k + q]) << q;
    }
    for (std::uint32_t rel = held & ~static_cast<std::uint32_t>(bits[0]); rel != 0; rel &= rel - 1) {
      const std::uint32_t e = k + static_cast<std::uint32_t>(__builtin_ctz(rel));
      rows.held[e] = 0;
      rows.histories[e] = Vec3{};
    }
    const auto itouch = hn::RebindMask(di, touch);
    hn::StoreU(compress(dx, touch), d, b.dx + n);
    hn::StoreU(compress(dy, touch), d, b.dy + n);
    hn::StoreU(compress(dz, touch), d, b.dz + n);
    hn::StoreU(compress(d2, touch), d, b.d2 + n);
    hn::StoreU(compress(jj, itouch), di, b.j + n);
    hn::StoreU(compress(hn::Add(hn::Set(di, static_cast<std::int64_t>(k)), lane), itouch), di, b.k + n);
    hn::StoreU(compress(owner, itouch), di, b.i + n);
    n += hn::CountTrue(d, touch);
    k += static_cast<std::uint32_t>(cnt);
    i = next;  // row i is done when the vector went on into the next
  }
  b.n = n;
  k_io = k;
  return i;
}

std::size_t GatherTouching(const Particles& p, const ListRows& rows, std::size_t i, std::uint32_t& k, std::size_t hi,
                           ContactBatch& b, const GrainSizes& sizes) {
  return sizes.uniform ? GatherTouchingOf<true>(p, rows, i, k, hi, b, sizes.radius)
                       : GatherTouchingOf<false>(p, rows, i, k, hi, b, 0.0);
}

template <bool kUniform>
void HertzMindlinBatchOf(const contact::HertzMindlin& law, const Particles& p, const Vec3* histories, ContactBatch& b,
                         double dt, const GrainSizes& sizes) {
  const hn::ScalableTag<double> d;
  const hn::RebindToSigned<decltype(d)> di;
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
  // uniform grains: the one radius, and R*, m* by the per-pair expressions, once
  const V r_all = hn::Set(d, sizes.radius), m_all = hn::Set(d, sizes.mass);
  const V R_eff_all = hn::Div(hn::Mul(r_all, r_all), hn::Add(r_all, r_all));
  const V m_eff_all = hn::Div(hn::Mul(m_all, m_all), hn::Add(m_all, m_all));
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
    const auto ii = hn::LoadU(di, b.i + c);
    const auto jj = hn::LoadU(di, b.j + c);
    const auto k1 = hn::LoadU(di, b.k + c);
    const auto k3 = hn::Add(k1, hn::Add(k1, k1));
    const V ri = kUniform ? r_all : hn::GatherIndex(d, rad, ii), rj = kUniform ? r_all : hn::GatherIndex(d, rad, jj);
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
    V R_eff = R_eff_all, m_eff = m_eff_all;
    if constexpr (!kUniform) {
      R_eff = hn::Div(hn::Mul(ri, rj), rsum);
      const V mi = hn::GatherIndex(d, mass, ii), mj = hn::GatherIndex(d, mass, jj);
      m_eff = hn::Div(hn::Mul(mi, mj), hn::Add(mi, mj));
    }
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
    if (hn::AllFalse(d, slip)) {  // no lane slips (most vectors in a dense packing): no division or root
      ftx = hn::Sub(ftx, hn::Mul(vtx, gamma_t));
      fty = hn::Sub(fty, hn::Mul(vty, gamma_t));
      ftz = hn::Sub(ftz, hn::Mul(vtz, gamma_t));
    } else {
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
    }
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

void HertzMindlinBatch(const contact::HertzMindlin& law, const Particles& p, const Vec3* histories, ContactBatch& b,
                       double dt, const GrainSizes& sizes) {
  if (sizes.uniform)
    HertzMindlinBatchOf<true>(law, p, histories, b, dt, sizes);
  else
    HertzMindlinBatchOf<false>(law, p, histories, b, dt, sizes);
}

// Simulation::half_kick for the Lanes(d) grains from grain i on: v += (h F) / m (v_z also
// -h g), w += (h T) / I.
template <bool kQ2, class D>
HWY_INLINE void KickLanes(D d, Particles& p, const double* im_, const double* iI_, std::size_t i, double h_,
                          double g_) {
  using V = hn::Vec<D>;
  auto load = [&](const double* a) { return hn::LoadU(d, a + i); };
  auto store = [&](V v, double* a) { hn::StoreU(v, d, a + i); };
  const V h = hn::Set(d, h_), im = load(im_), iI = load(iI_);
  store(hn::Add(load(p.vx.data()), hn::Mul(hn::Mul(h, load(p.fx.data())), im)), p.vx.data());
  store(hn::Add(load(p.vz.data()), hn::Mul(h, hn::Sub(hn::Mul(load(p.fz.data()), im), hn::Set(d, g_)))), p.vz.data());
  store(hn::Add(load(p.wy.data()), hn::Mul(hn::Mul(h, load(p.ty.data())), iI)), p.wy.data());
  if constexpr (!kQ2) {
    store(hn::Add(load(p.vy.data()), hn::Mul(hn::Mul(h, load(p.fy.data())), im)), p.vy.data());
    store(hn::Add(load(p.wx.data()), hn::Mul(hn::Mul(h, load(p.tx.data())), iI)), p.wx.data());
    store(hn::Add(load(p.wz.data()), hn::Mul(hn::Mul(h, load(p.tz.data())), iI)), p.wz.data());
  }
}

template <bool kQ2>
void HalfKickOf(Particles& p, const double* im, const double* iI, std::size_t lo, std::size_t hi, double h, double g) {
  const hn::ScalableTag<double> d;
  const hn::CappedTag<double, 1> d1;  // the last grains, which fill no vector
  std::size_t i = lo;
  for (; i + hn::Lanes(d) <= hi; i += hn::Lanes(d)) KickLanes<kQ2>(d, p, im, iI, i, h, g);
  for (; i < hi; ++i) KickLanes<kQ2>(d1, p, im, iI, i, h, g);
}

void HalfKick(Particles& p, const double* im, const double* iI, std::size_t lo, std::size_t hi, double h, double g,
              bool quasi2d) {
  if (quasi2d)
    HalfKickOf<true>(p, im, iI, lo, hi, h, g);
  else
    HalfKickOf<false>(p, im, iI, lo, hi, h, g);
}

// Simulation::step's opening (contact_batch.hpp, open_step) for the Lanes(d) grains from
// grain i on (the last grains, which fill no vector, go one lane at a time: Highway's
// masked loads read whole vectors on SSE4). `below`, `moved`: the lanes that have been.
template <bool kQ2, bool kBuilt, class D, class M>
HWY_INLINE void OpenLanes(D d, Particles& p, const double* im_, const double* iI_, std::size_t i, const StepOpening& o,
                          StepOpened& r, M& below, M& moved) {
  using V = hn::Vec<D>;
  auto load = [&](const double* a) { return hn::LoadU(d, a + i); };
  auto store = [&](V v, double* a) { hn::StoreU(v, d, a + i); };
  const V dt = hn::Set(d, o.dt), zero = hn::Zero(d);
  KickLanes<kQ2>(d, p, im_, iI_, i, o.h, o.g);
  V y = zero;
  if constexpr (!kQ2) {
    y = hn::Add(load(p.y.data()), hn::Mul(dt, load(p.vy.data())));
    store(y, p.y.data());
  }
  for (double* f : {p.fx.data(), p.fy.data(), p.fz.data(), p.tx.data(), p.ty.data(), p.tz.data()}) store(zero, f);
  const V x = hn::Add(load(p.x.data()), hn::Mul(dt, load(p.vx.data())));
  store(x, p.x.data());
  const V z_old = load(p.z.data());
  const V z = hn::Add(z_old, hn::Mul(dt, load(p.vz.data())));
  store(z, p.z.data());
  const auto down = hn::And(hn::Ge(z_old, zero), hn::Lt(z, zero));
  const auto up = hn::And(hn::Lt(z_old, zero), hn::Ge(z, zero));
  if (!hn::AllFalse(d, hn::Or(down, up))) {  // rare: counted grain by grain, in order
    std::uint8_t db[8] = {}, ub[8] = {};
    hn::StoreMaskBits(d, down, db);
    hn::StoreMaskBits(d, up, ub);
    for (std::size_t q = 0; q < hn::Lanes(d); ++q) {
      if ((db[q / 8] >> (q % 8)) & 1) {
        ++r.crossed;
        r.crossed_mass += p.mass[i + q];
      } else if ((ub[q / 8] >> (q % 8)) & 1) {
        --r.crossed;
        r.crossed_mass -= p.mass[i + q];
      }
    }
  }
  below = hn::Or(below, hn::Lt(z, hn::Set(d, o.z_exit)));
  if constexpr (kBuilt) {
    const V dx = hn::Sub(x, load(o.x0)), dy = hn::Sub(y, load(o.y0)), dz = hn::Sub(z, load(o.z0));
    const V d2 = hn::Add(hn::Add(hn::Mul(dx, dx), hn::Mul(dy, dy)), hn::Mul(dz, dz));
    moved = hn::Or(moved, hn::Gt(d2, hn::Set(d, o.lim2)));
  }
}

template <bool kQ2, bool kBuilt>
StepOpened OpenStepOf(Particles& p, const double* im, const double* iI, std::size_t lo, std::size_t hi,
                      const StepOpening& o) {
  const hn::ScalableTag<double> d;
  const std::size_t L = hn::Lanes(d);
  const hn::CappedTag<double, 1> d1;
  StepOpened r;
  auto below = hn::FirstN(d, 0), moved = below;  // no lane yet
  auto below1 = hn::FirstN(d1, 0), moved1 = below1;
  std::size_t i = lo;
  for (; i + L <= hi; i += L) OpenLanes<kQ2, kBuilt>(d, p, im, iI, i, o, r, below, moved);
  for (; i < hi; ++i) OpenLanes<kQ2, kBuilt>(d1, p, im, iI, i, o, r, below1, moved1);
  r.below = !hn::AllFalse(d, below) || !hn::AllFalse(d1, below1);
  r.moved = !hn::AllFalse(d, moved) || !hn::AllFalse(d1, moved1);
  return r;
}

StepOpened OpenStep(Particles& p, const double* im, const double* iI, std::size_t lo, std::size_t hi,
                    const StepOpening& o) {
  const bool built = o.x0 != nullptr;
  if (o.quasi2d)
    return built ? OpenStepOf<true, true>(p, im, iI, lo, hi, o) : OpenStepOf<true, false>(p, im, iI, lo, hi, o);
  return built ? OpenStepOf<false, true>(p, im, iI, lo, hi, o) : OpenStepOf<false, false>(p, im, iI, lo, hi, o);
}

}  // namespace siloflow::sim::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace siloflow::sim {
namespace {

// One compiled instruction set: its Highway target bit and its two kernels.
struct Kernels {
  std::int64_t target;
  std::size_t (*scan)(const Particles&, const ListRows&, std::size_t, std::uint32_t&, std::size_t, ContactBatch&,
                      const GrainSizes&);
  void (*law)(const contact::HertzMindlin&, const Particles&, const Vec3*, ContactBatch&, double, const GrainSizes&);
  StepOpened (*open)(Particles&, const double*, const double*, std::size_t, std::size_t, const StepOpening&);
  void (*kick)(Particles&, const double*, const double*, std::size_t, std::size_t, double, double, bool);
};

// What the processor runs, best first (Highway's own requirements for each target).
std::vector<Kernels> supported_kernels() {
  std::vector<Kernels> k;
#if defined(__x86_64__)
  __builtin_cpu_init();
  const bool sse4 = __builtin_cpu_supports("sse4.2") && __builtin_cpu_supports("pclmul") &&
                    __builtin_cpu_supports("aes") && __builtin_cpu_supports("ssse3");
  const bool avx2 = sse4 && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
                    __builtin_cpu_supports("bmi2") && __builtin_cpu_supports("f16c");
  const bool avx3 = avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                    __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw");
  // SILOFLOW_SIMD=avx2, sse4 or scalar caps the instruction set (profiling, comparisons):
  // the widest allowed, 3 (AVX-512) down to 0 (scalar lanes)
  int widest = 3;
  if (const char* c = std::getenv("SILOFLOW_SIMD"); c != nullptr && *c != '\0') {
    const std::string cap = c;
    if (cap == "avx2")
      widest = 2;
    else if (cap == "sse4")
      widest = 1;
    else if (cap == "scalar")
      widest = 0;
    else
      std::fprintf(stderr, "siloflow: SILOFLOW_SIMD=%s is not one of avx2, sse4, scalar: ignored\n", c);
  }
  if (avx3 && widest >= 3)
    k.push_back({HWY_AVX3, &N_AVX3::GatherTouching, &N_AVX3::HertzMindlinBatch, &N_AVX3::OpenStep, &N_AVX3::HalfKick});
  if (avx2 && widest >= 2)
    k.push_back({HWY_AVX2, &N_AVX2::GatherTouching, &N_AVX2::HertzMindlinBatch, &N_AVX2::OpenStep, &N_AVX2::HalfKick});
  if (sse4 && widest >= 1)
    k.push_back({HWY_SSE4, &N_SSE4::GatherTouching, &N_SSE4::HertzMindlinBatch, &N_SSE4::OpenStep, &N_SSE4::HalfKick});
  k.push_back(
      {HWY_SCALAR, &N_SCALAR::GatherTouching, &N_SCALAR::HertzMindlinBatch, &N_SCALAR::OpenStep, &N_SCALAR::HalfKick});
#else
  k.push_back({HWY_STATIC_TARGET, &HWY_STATIC_DISPATCH(GatherTouching), &HWY_STATIC_DISPATCH(HertzMindlinBatch),
               &HWY_STATIC_DISPATCH(OpenStep), &HWY_STATIC_DISPATCH(HalfKick)});
#endif
  return k;
}

const std::vector<Kernels>& kernels() {
  static const std::vector<Kernels> k = supported_kernels();
  return k;
}
std::atomic<std::size_t> chosen{0};  // index into kernels(): the best unless a test forced another
const Kernels& current() { return kernels()[chosen.load(std::memory_order_relaxed)]; }

}  // namespace

GrainSizes GrainSizes::of(const Particles& p) {
  if (p.size() == 0) return {};
  const double r = p.radius[0], m = p.mass[0];
  for (std::size_t i = 1; i < p.size(); ++i)
    if (p.radius[i] != r || p.mass[i] != m) return {};
  return {true, r, m};
}

std::size_t gather_touching(const Particles& p, const ListRows& rows, std::size_t i, std::uint32_t& k, std::size_t hi,
                            ContactBatch& b, const GrainSizes& sizes) {
  return current().scan(p, rows, i, k, hi, b, sizes);
}

void hertz_mindlin_batch(const contact::HertzMindlin& law, const Particles& p, const Vec3* histories, ContactBatch& b,
                         double dt, const GrainSizes& sizes) {
  if (b.n == 0) return;
  current().law(law, p, histories, b, dt, sizes);
}

StepOpened open_step(Particles& p, const double* inv_mass, const double* inv_inertia, std::size_t lo, std::size_t hi,
                     const StepOpening& o) {
  return current().open(p, inv_mass, inv_inertia, lo, hi, o);
}

void half_kick_range(Particles& p, const double* inv_mass, const double* inv_inertia, std::size_t lo, std::size_t hi,
                     double h, double g, bool quasi2d) {
  current().kick(p, inv_mass, inv_inertia, lo, hi, h, g, quasi2d);
}

const char* contact_kernel_target() { return hwy::TargetName(current().target); }

std::vector<std::int64_t> contact_kernel_targets() {
  std::vector<std::int64_t> t;
  for (const Kernels& k : kernels()) t.push_back(k.target);
  return t;
}

const char* contact_kernel_target_name(std::int64_t target) { return hwy::TargetName(target); }

void force_contact_kernel_target(std::int64_t target) {
  std::size_t at = 0;
  for (std::size_t q = 0; q < kernels().size(); ++q)
    if (kernels()[q].target == target) at = q;
  chosen.store(at, std::memory_order_relaxed);
}

}  // namespace siloflow::sim
#endif
