// RunAccumulator (accumulator.hpp): the online (r, z) averages of one run.
//
// Per used snapshot (after the transient):
//   1. bin the grains. Box kernel: each grain goes to one elementary (r, z)
//      cell (grid_rz.hpp); then each cell touched by this snapshot (found by a
//      bitmap, in index order) adds its sums to the bins whose windows hold it,
//      and each bin so touched is processed in step 2 (in index order); the
//      cost is O(grains + touched cells and bins), plus a scan of the bitmaps
//      (one bit per cell and per bin). Smooth kernels (kernel.hpp): each grain
//      adds phi-weighted sums to the bins within the kernel's support, then
//      every bin is processed (O(bins)). A grain in no bin (box: in no window;
//      smooth: phi = 0 for every bin centre) counts in `outside`, once per
//      used snapshot.
//   2. per bin with data (w > 0; w = count (box) or sum(phi) (smooth)), the
//      open batch (batch_means.hpp) gets plain sums:
//        v_z:  + sum(w_i v_z,i) / w (the snapshot mean), and one more snapshot with data;
//        W:    + w;
//        F:    + sum(w_i R_i^3 v_z,i);
//        P:    + sum(w_i R_i^3) (3D) or sum(w_i R_i^2) (2D),
//      R the grain radius from the snapshot's radius array, else d/2. An empty
//      bin adds nothing (a snapshot value of 0 for W, F, P). P is only kept from
//      the first snapshot with radii on; before it P = (d/2)^3 W (3D) or
//      (d/2)^2 W (2D), written into P's sums then.
//   3. the means (fields()), with n_used the used snapshots and V the box
//      volume or V_eff of the bin's r:
//        v_z      = (sum of the snapshot means) / (snapshots with data)
//        density  = W_total / (V n_used)
//        flux     = rho 4/3 pi F_total / (V n_used)          (m = rho pi/6 (2R)^3)
//        packing  = c P_total / (V n_used),  c = 4/3 pi (3D), pi (2D)
//      i.e. the means over snapshots of the per-snapshot v_z (over the
//      snapshots where the bin had data), number density w / V, mass-flux
//      density sum(w_i m_i v_z,i) / V and packing sum(w_i vol_i) / V (over
//      every used snapshot, an empty bin giving 0). The totals are the sums of
//      the batch sums (complete batches and the open one; batch sums are
//      merged pairwise as batches double). Errors: batch means of v_z, W and F
//      (density and flux errors scale those of W and F by 1/V and rho 4/3 pi / V).
//      count = W_total (box) or the phi > 0 visits (smooth).
//   4. flow rate: dt = discharge_time - previous snapshot's discharge_time
//      (when sequence numbers were skipped just before this snapshot and
//      RunInfo::snapshot_interval > 0, dt = snapshot_interval instead, because
//      the header's crossings only cover the interval since the sender's
//      previous snapshot). Per snapshot w = crossed_mass/dt and crossed/dt go
//      to their own batch means (same partition); W = sum crossed_mass / sum dt,
//      W_grains = sum crossed / sum dt, averaged_time = sum dt. A snapshot
//      with dt <= 0 adds its crossings but no time and no rate.
// Transient: transient_time >= 0: snapshots with discharge_time <= T are not
// used; the last of them gives the first interval's start. If no snapshot
// <= T was received, the first one after T starts at discharge_time -
// snapshot_interval when that is known (> 0); otherwise it only serves as the
// reference time and is not used. transient_time < 0: transient.hpp.
// end_time > 0: snapshots with discharge_time > end_time are not used (received
// and counted in `total` only).
// Sequence numbers: a snapshot with seq <= the last one accumulated (a
// duplicate or one out of order) is ignored; seq > last + 1 adds the skipped
// numbers to `gaps` (the first snapshot counts from 0: run_start is seq 0).
#include "siloflow/collector/accumulator.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <type_traits>

#include "siloflow/collector/batch_means.hpp"
#include "siloflow/collector/grid_rz.hpp"
#include "siloflow/collector/kernel.hpp"
#include "siloflow/collector/transient.hpp"

namespace siloflow::collector {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = std::numbers::pi;

struct Sums {
  double n, vz, mvz, vol;  // count; sum v_z; sum radius^3 v_z; sum radius^3 (3D) or radius^2 (2D)
};
struct Sums2 {
  double n, vz;  // count; sum v_z (snapshots without radii)
};
struct SmoothSums {
  double n, w, vz, mvz, vol;  // visits; sum phi; phi-weighted sums as in Sums
};

[[noreturn]] void bad_grid(const std::string& what) { throw std::invalid_argument(what); }

int count_centres(double first, double last, double s) {
  const double k = (last - first) / s;
  if (!(k >= -1e-9)) return 0;
  return static_cast<int>(std::floor(k + 1e-9)) + 1;
}
}  // namespace

struct RunAccumulator::Impl {
  BinningSpec spec;
  proto::RunInfo run;
  int dim = 3;
  double d = 0, s = 0, inv_s = 0, h_r = 0, h_z = 0;
  KernelKind kind = KernelKind::box;
  SmoothKernel sk;
  BinAxis ax_r, ax_z;
  int nr = 0, nz = 0;
  std::size_t nbins = 0;
  std::vector<double> inv_vol;         // per r index: 1 / (box volume or V_eff)
  double mass_coef = 0, vol_coef = 0;  // m = mass_coef r^3; vol = vol_coef r^3 (3D) or r^2 (2D)
  double r03 = 0, r0p = 0;             // (d/2)^3; (d/2)^3 (3D) or (d/2)^2 (2D)

  // per-snapshot scratch. Box: elementary cells and bins, each with a bitmap
  // (one row of 64-bit words per z index) of the entries touched in this
  // snapshot; every entry is zero again when the snapshot is done.
  std::vector<Sums2> cells2;       // cells, snapshots without radii (half the memory traffic)
  std::vector<Sums> cells4, bsum;  // cells4: snapshots with radii (allocated at the first)
  std::vector<std::uint64_t> cell_bits, bin_bits;
  std::size_t cell_words = 0, bin_words = 0;            // words per row
  std::vector<int> rw_begin, rw_end, zw_begin, zw_end;  // covered cell -> windows [begin, end) holding it
  std::vector<SmoothSums> ssum;
  std::vector<double> dr2_scratch, er_scratch;  // smooth kernels: per-grain r factors

  // running state: batch sums (batch_means.hpp), the open batch included
  BatchMeans vzb;                   // v_z: series b, one value per used snapshot with data in bin b
  BatchMeans sumb;                  // dense: [0, N) sum w, [N, 2N) flux sum, [2N, 3N) packing sum (see pack_live)
  bool pack_live = false;           // packing sums kept (from the first snapshot with radii on)
  std::vector<std::int64_t> count;  // smooth kernels: grain visits (box: the w sums)
  BatchMeans rate;                  // series 0: mass rate, 1: grain rate
  TransientDetector detector;

  std::int64_t total = 0, used = 0, gaps = 0, crossed = 0, outside = 0, stale = 0;
  std::uint64_t last_seq = 0;
  bool any = false;
  double crossed_mass = 0, averaged_time = 0;
  bool transient_done = false, have_prev = false;
  double transient_end = kNaN, prev_t = 0;

  Impl(const BinningSpec& sp, const proto::RunInfo& ri);
  void check_arrays(const proto::SnapshotArrays& a) const;
  void use(const proto::SnapshotHeader& h, const proto::SnapshotArrays& a, bool gap_before);
  template <int Dim, bool Radius> void bin_box(const proto::SnapshotArrays& a);
  template <bool Radius> void box_to_batch();
  template <int Dim, bool Radius> void bin_smooth(const proto::SnapshotArrays& a);
  template <bool Radius> void smooth_to_batch();
};

RunAccumulator::Impl::Impl(const BinningSpec& sp, const proto::RunInfo& ri)
    : spec(sp), run(ri), detector(sp.transient_window) {
  validate(spec);
  if (run.dim != 2 && run.dim != 3) {
    std::ostringstream m;
    m << "run " << run.run_id << ": dim = " << run.dim << ": must be 2 or 3";
    bad_grid(m.str());
  }
  if (!(run.d > 0) || !std::isfinite(run.d)) bad_grid("run " + run.run_id + ": grain diameter d must be > 0");
  dim = run.dim;
  d = run.d;
  kind = kernel_kind(spec.kernel);
  s = spec.spacing_d * d;
  inv_s = 1.0 / s;
  h_r = spec.r_window_d * d / 2;
  h_z = (spec.z_window_d > 0 ? spec.z_window_d : (dim == 3 ? 1.0 : 1.5)) * d / 2;

  const double r_max = spec.r_max_d > 0 ? spec.r_max_d * d : run.silo_radius;
  if (!(r_max >= 0) || !std::isfinite(r_max) || (spec.r_max_d == 0 && !(run.silo_radius > 0)))
    bad_grid("binning.r_max_d = 0 takes the silo radius, but run " + run.run_id +
             " gives silo_radius = " + std::to_string(run.silo_radius) + ": set binning.r_max_d");
  const double z_min = spec.z_min_d * d;
  const double z_max = spec.z_max_d != 0 ? spec.z_max_d * d : std::max(4 * run.aperture_radius, 10 * d);
  nr = count_centres(0.0, r_max, s);
  nz = count_centres(z_min, z_max, s);
  if (nr < 1 || nz < 1) {
    std::ostringstream m;
    m << "binning.z_min_d = " << spec.z_min_d << ": above z_max = " << z_max / d << " d: no z bins";
    bad_grid(m.str());
  }
  nbins = static_cast<std::size_t>(nr) * static_cast<std::size_t>(nz);
  if (nbins > 4'000'000 || nbins * 3 * 2 * static_cast<std::size_t>(spec.batches) > 300'000'000) {
    std::ostringstream m;
    m << "binning.spacing_d = " << spec.spacing_d << ": gives " << nr << " x " << nz
      << " bins (with binning.batches = " << spec.batches << "), too many to hold: raise the spacing or"
      << " lower r_max_d / z_max_d / batches";
    bad_grid(m.str());
  }
  ax_r = BinAxis(0.0, s, nr, h_r);
  ax_z = BinAxis(z_min, s, nz, h_z);

  inv_vol.resize(nr);
  if (kind == KernelKind::box) {
    for (int i = 0; i < nr; ++i) inv_vol[i] = 1.0 / box_bin_volume(dim, ax_r.centres()[i], h_r, h_z);
    const int ncr = ax_r.cells(), ncz = ax_z.cells();
    cells2.assign(static_cast<std::size_t>(ncr) * ncz, Sums2{});
    bsum.assign(nbins, Sums{});
    cell_words = (static_cast<std::size_t>(ncr) + 63) / 64;
    bin_words = (static_cast<std::size_t>(nr) + 63) / 64;
    cell_bits.assign(cell_words * static_cast<std::size_t>(ncz), 0);
    bin_bits.assign(bin_words * static_cast<std::size_t>(nz), 0);
    // the windows holding each covered cell: contiguous, as the windows' cell
    // ranges are non-decreasing in the window index
    auto invert = [](const BinAxis& ax, std::vector<int>& wb, std::vector<int>& we) {
      wb.assign(ax.cells(), ax.size());
      we.assign(ax.cells(), 0);
      for (int i = 0; i < ax.size(); ++i)
        for (int j = ax.cell_begin(i); j < ax.cell_end(i); ++j) {
          wb[j] = std::min(wb[j], i);
          we[j] = std::max(we[j], i + 1);
        }
    };
    invert(ax_r, rw_begin, rw_end);
    invert(ax_z, zw_begin, zw_end);
  } else {
    sk = SmoothKernel(kind, spec.kernel_width_d * d);
    for (int i = 0; i < nr; ++i) inv_vol[i] = 1.0 / effective_volume(sk, ax_r.centres()[i], dim);
    ssum.assign(nbins, SmoothSums{});
    const std::size_t span = static_cast<std::size_t>(std::ceil(2 * sk.support * inv_s)) + 4;
    dr2_scratch.assign(span, 0.0);
    er_scratch.assign(span, 0.0);
    count.assign(nbins, 0);
  }
  const double rad = d / 2;
  mass_coef = run.density * 4.0 / 3.0 * kPi;
  vol_coef = dim == 3 ? 4.0 / 3.0 * kPi : kPi;
  r03 = rad * rad * rad;
  r0p = dim == 3 ? r03 : rad * rad;

  // batches at least min_batch_time long (in snapshots of this run's interval; unknown interval: 1)
  const std::int64_t first =
      spec.min_batch_time > 0 && run.snapshot_interval > 0
          ? std::max<std::int64_t>(
                1, static_cast<std::int64_t>(std::ceil(spec.min_batch_time / run.snapshot_interval - 1e-9)))
          : 1;
  vzb = BatchMeans(nbins, spec.batches, false, first);
  sumb = BatchMeans(3 * nbins, spec.batches, true, first);
  rate = BatchMeans(2, spec.batches, false, first);
}

void RunAccumulator::Impl::check_arrays(const proto::SnapshotArrays& a) const {
  const std::size_t n = a.z.size();
  auto need = [&](std::size_t got, const char* name) {
    if (got != n) {
      std::ostringstream m;
      m << "run " << run.run_id << ": snapshot array " << name << " has " << got << " values, z has " << n;
      throw std::invalid_argument(m.str());
    }
  };
  need(a.x.size(), "x");
  need(a.vz.size(), "vz");
  if (dim == 3) need(a.y.size(), "y");
  if (!a.radius.empty()) need(a.radius.size(), "radius");
}

// Long (~80 lines) on purpose: the per-grain binning loop of every snapshot (the collector's
// hot path), kept whole so the compiler sees one loop.
template <int Dim, bool Radius> void RunAccumulator::Impl::bin_box(const proto::SnapshotArrays& a) {
  const std::size_t n = a.z.size();
  const double* X = a.x.data();
  const double* Y = a.y.data();
  const double* Z = a.z.data();
  const double* VZ = a.vz.data();
  const double* RAD = a.radius.data();
  using Cell = std::conditional_t<Radius, Sums, Sums2>;
  Cell* C;
  if constexpr (Radius) {
    if (cells4.empty()) cells4.assign(cells2.size(), Sums{});
    C = cells4.data();
  } else {
    C = cells2.data();
  }
  std::uint64_t* CB = cell_bits.data();
  const std::size_t ncr = static_cast<std::size_t>(ax_r.cells());
  std::int64_t out = 0;
  for (std::size_t g = 0; g < n; ++g) {
    double r;
    if constexpr (Dim == 3) {
      r = std::sqrt(X[g] * X[g] + Y[g] * Y[g]);
    } else {
      r = std::fabs(X[g]);
    }
    const int jr = ax_r.cell(r);
    const int jz = ax_z.cell(Z[g]);
    if ((jr | jz) < 0) {
      ++out;
      continue;
    }
    const std::size_t ur = static_cast<std::size_t>(jr), uz = static_cast<std::size_t>(jz);
    CB[uz * cell_words + (ur >> 6)] |= std::uint64_t{1} << (ur & 63);
    Cell& c = C[uz * ncr + ur];
    const double v = VZ[g];
    c.n += 1.0;
    c.vz += v;
    if constexpr (Radius) {
      const double R = RAD[g], R2 = R * R, R3 = R2 * R;
      c.mvz += R3 * v;
      c.vol += Dim == 3 ? R3 : R2;
    }
  }
  outside += out;

  // touched cells (in index order) -> the bins whose windows hold them
  const int ncz = ax_z.cells();
  Sums* BS = bsum.data();
  std::uint64_t* BB = bin_bits.data();
  for (int k = 0; k < ncz; ++k) {
    std::uint64_t* row_bits = CB + static_cast<std::size_t>(k) * cell_words;
    Cell* crow = C + static_cast<std::size_t>(k) * ncr;
    const int lb = zw_begin[k], le = zw_end[k];
    for (std::size_t w = 0; w < cell_words; ++w) {
      std::uint64_t m = row_bits[w];
      if (m == 0) continue;
      row_bits[w] = 0;
      do {
        const int j = static_cast<int>(w * 64) + std::countr_zero(m);
        m &= m - 1;
        const Cell c = crow[j];
        crow[j] = Cell{};
        const int ib = rw_begin[j], ie = rw_end[j];
        for (int l = lb; l < le; ++l) {
          Sums* brow = BS + static_cast<std::size_t>(l) * nr;
          std::uint64_t* bbits = BB + static_cast<std::size_t>(l) * bin_words;
          for (int i = ib; i < ie; ++i) {
            brow[i].n += c.n;
            brow[i].vz += c.vz;
            if constexpr (Radius) {
              brow[i].mvz += c.mvz;
              brow[i].vol += c.vol;
            }
            bbits[static_cast<unsigned>(i) >> 6] |= std::uint64_t{1} << (i & 63);
          }
        }
      } while (m != 0);
    }
  }
  box_to_batch<Radius>();
}

// Touched bins (index order) -> the open batch's sums; the bins' scratch is zeroed.
template <bool Radius> void RunAccumulator::Impl::box_to_batch() {
  double* VS = vzb.open_sums();
  std::int32_t* VN = vzb.open_counts();
  double* SW = sumb.open_sums();
  double* SF = SW + nbins;
  double* SP = SF + nbins;
  Sums* BS = bsum.data();
  const bool pack = pack_live;
  for (int l = 0; l < nz; ++l) {
    std::uint64_t* row_bits = bin_bits.data() + static_cast<std::size_t>(l) * bin_words;
    const std::size_t row = static_cast<std::size_t>(l) * nr;
    for (std::size_t w = 0; w < bin_words; ++w) {
      std::uint64_t m = row_bits[w];
      if (m == 0) continue;
      row_bits[w] = 0;
      do {
        const std::size_t b = row + w * 64 + static_cast<std::size_t>(std::countr_zero(m));
        m &= m - 1;
        const Sums t = BS[b];
        BS[b] = Sums{0, 0, 0, 0};
        VS[b] += t.vz / t.n;  // t.n >= 1: touched
        ++VN[b];
        SW[b] += t.n;
        SF[b] += Radius ? t.mvz : r03 * t.vz;
        if (pack) SP[b] += Radius ? t.vol : r0p * t.n;
      } while (m != 0);
    }
  }
}

template <int Dim, bool Radius> void RunAccumulator::Impl::bin_smooth(const proto::SnapshotArrays& a) {
  const std::size_t n = a.z.size();
  const double S = sk.support, S2 = S * S;
  const std::vector<double>& rc = ax_r.centres();
  const std::vector<double>& zc = ax_z.centres();
  const double z0 = zc.front(), zl = zc.back(), rl = rc.back();
  std::fill(ssum.begin(), ssum.end(), SmoothSums{});
  const bool gauss = sk.kind == KernelKind::gaussian;
  const double inv_2sig2 = 0.5 / (sk.width * sk.width);
  std::int64_t out = 0;
  for (std::size_t g = 0; g < n; ++g) {
    double r;
    if constexpr (Dim == 3) {
      r = std::sqrt(a.x[g] * a.x[g] + a.y[g] * a.y[g]);
    } else {
      r = std::fabs(a.x[g]);
    }
    const double z = a.z[g], v = a.vz[g];
    if (!(r < rl + S && z > z0 - S && z < zl + S)) {
      ++out;
      continue;
    }
    const int i0 = std::max(0, static_cast<int>(std::ceil((r - S) * inv_s - 1e-9)));
    const int i1 = std::min(nr - 1, static_cast<int>(std::floor((r + S) * inv_s + 1e-9)));
    const int k0 = std::max(0, static_cast<int>(std::ceil((z - z0 - S) * inv_s - 1e-9)));
    const int k1 = std::min(nz - 1, static_cast<int>(std::floor((z - z0 + S) * inv_s + 1e-9)));
    double mv = 0, vol = 0;
    if constexpr (Radius) {
      const double R = a.radius[g], R2 = R * R, R3 = R2 * R;
      mv = R3 * v;
      vol = Dim == 3 ? R3 : R2;
    }
    // r factors once per grain: dr^2, and for the gaussian exp(-dr^2 / 2 sigma^2)
    // (phi = exp(-dr^2/2s^2) exp(-dz^2/2s^2) inside the cut)
    double* DR2 = dr2_scratch.data();
    double* ER = er_scratch.data();
    for (int i = i0; i <= i1; ++i) {
      const double dr = r - rc[i];
      DR2[i - i0] = dr * dr;
      if (gauss) ER[i - i0] = std::exp(-DR2[i - i0] * inv_2sig2);
    }
    bool hit = false;
    for (int k = k0; k <= k1; ++k) {
      const double dz = z - zc[k], dz2 = dz * dz;
      if (!(dz2 < S2)) continue;
      const double ez = gauss ? std::exp(-dz2 * inv_2sig2) : 0.0;
      SmoothSums* row = ssum.data() + static_cast<std::size_t>(k) * nr;
      for (int i = i0; i <= i1; ++i) {
        const double d2 = DR2[i - i0] + dz2;
        if (!(d2 < S2)) continue;
        const double phi = gauss ? ER[i - i0] * ez : sk.phi2(d2);
        if (!(phi > 0)) continue;
        SmoothSums& b = row[i];
        b.n += 1;
        b.w += phi;
        b.vz += phi * v;
        if constexpr (Radius) {
          b.mvz += phi * mv;
          b.vol += phi * vol;
        }
        hit = true;
      }
    }
    if (!hit) ++out;
  }
  outside += out;
}

// Smooth kernels: every bin's sums -> the open batch's sums (O(bins)).
template <bool Radius> void RunAccumulator::Impl::smooth_to_batch() {
  double* VS = vzb.open_sums();
  std::int32_t* VN = vzb.open_counts();
  double* SW = sumb.open_sums();
  double* SF = SW + nbins;
  double* SP = SF + nbins;
  const bool pack = pack_live;
  for (std::size_t b = 0; b < nbins; ++b) {
    const SmoothSums& t = ssum[b];
    if (!(t.n > 0)) continue;
    count[b] += static_cast<std::int64_t>(t.n);
    if (t.w > 0) {
      VS[b] += t.vz / t.w;
      ++VN[b];
    }
    SW[b] += t.w;
    SF[b] += Radius ? t.mvz : r03 * t.vz;
    if (pack) SP[b] += Radius ? t.vol : r0p * t.w;
  }
}

void RunAccumulator::Impl::use(const proto::SnapshotHeader& h, const proto::SnapshotArrays& a, bool gap_before) {
  ++used;
  const double t = h.discharge_time;
  const double dt = gap_before && run.snapshot_interval > 0 ? run.snapshot_interval : t - prev_t;
  prev_t = t;
  crossed += h.crossed;
  crossed_mass += h.crossed_mass;
  if (dt > 0) {
    averaged_time += dt;
    rate.add(0, h.crossed_mass / dt);
    rate.add(1, static_cast<double>(h.crossed) / dt);
  }
  rate.end_snapshot();

  const bool radius = !a.radius.empty();
  if (radius && !pack_live) {
    // until now every packing sum was r0p times the w sum: write those out
    // (every slot, the open one included) and keep packing sums from here on
    pack_live = true;
    for (int k = 0; k <= sumb.batches(); ++k) {
      double* S = sumb.sums(k);
      for (std::size_t b = 0; b < nbins; ++b) S[2 * nbins + b] = r0p * S[b];
    }
  }
  if (kind == KernelKind::box) {
    if (dim == 3)
      radius ? bin_box<3, true>(a) : bin_box<3, false>(a);
    else
      radius ? bin_box<2, true>(a) : bin_box<2, false>(a);
  } else {
    if (dim == 3)
      radius ? bin_smooth<3, true>(a) : bin_smooth<3, false>(a);
    else
      radius ? bin_smooth<2, true>(a) : bin_smooth<2, false>(a);
    radius ? smooth_to_batch<true>() : smooth_to_batch<false>();
  }
  vzb.end_snapshot();
  sumb.end_snapshot();
}

RunAccumulator::RunAccumulator(const BinningSpec& spec, const proto::RunInfo& run)
    : impl_(std::make_unique<Impl>(spec, run)) {}
RunAccumulator::~RunAccumulator() = default;
RunAccumulator::RunAccumulator(RunAccumulator&&) noexcept = default;
RunAccumulator& RunAccumulator::operator=(RunAccumulator&&) noexcept = default;

std::int64_t RunAccumulator::snapshots() const { return impl_->total; }

void RunAccumulator::add(std::uint64_t seq, const proto::SnapshotHeader& h, const proto::SnapshotArrays& a) {
  Impl& m = *impl_;
  m.check_arrays(a);
  if (m.any && seq <= m.last_seq) {
    ++m.stale;
    return;
  }
  const bool gap_before = m.any && seq > m.last_seq + 1;
  if (seq > m.last_seq + 1) m.gaps += static_cast<std::int64_t>(seq - m.last_seq - 1);
  m.last_seq = seq;
  m.any = true;
  ++m.total;
  const double t = h.discharge_time;
  if (m.spec.end_time > 0 && t > m.spec.end_time) return;  // after the window asked for
  if (!m.transient_done) {
    if (m.spec.transient_time >= 0) {
      if (t <= m.spec.transient_time) {
        m.prev_t = t;
        m.have_prev = true;
        return;
      }
      m.transient_done = true;
      if (!m.have_prev) {
        if (m.run.snapshot_interval > 0) {
          m.prev_t = t - m.run.snapshot_interval;
        } else {  // no earlier time known: this snapshot only starts the clock
          m.prev_t = t;
          m.transient_end = t;
          return;
        }
      }
      m.transient_end = m.prev_t;
    } else {
      if (!m.detector.add(h.crossed)) return;
      m.transient_done = true;
      m.transient_end = t;
      m.prev_t = t;
      return;
    }
  }
  m.use(h, a, gap_before);
}

proto::Fields RunAccumulator::fields() const {
  const Impl& m = *impl_;
  proto::Fields f;
  f.run_id = m.run.run_id;
  f.dim = m.dim;
  f.r = m.ax_r.centres();
  f.z = m.ax_z.centres();
  f.r_half = m.h_r;
  f.z_half = m.h_z;
  f.kernel = kernel_name(m.kind);
  f.kernel_width = m.kind == KernelKind::box ? 0.0 : m.sk.width;
  const std::size_t N = m.nbins;
  f.vz_mean.resize(N);
  f.vz_sem.resize(N);
  f.density_mean.resize(N);
  f.density_sem.resize(N);
  f.packing_mean.resize(N);
  f.flux_mean.resize(N);
  f.flux_sem.resize(N);
  f.count.resize(N);
  f.snapshots_with_data.resize(N);
  const bool any_used = m.used > 0;
  const double inv_used = any_used ? 1.0 / static_cast<double>(m.used) : kNaN;
  const bool box = m.kind == KernelKind::box;
  for (std::size_t b = 0; b < N; ++b) {
    const double iv = m.inv_vol[b % static_cast<std::size_t>(m.nr)];
    const BatchMeans::Summary v = m.vzb.summary(b);
    const BatchMeans::Summary w = m.sumb.summary(b);
    const BatchMeans::Summary fl = m.sumb.summary(N + b);
    const double psum = m.pack_live ? m.sumb.summary(2 * N + b).sum : m.r0p * w.sum;
    f.vz_mean[b] = v.n > 0 ? v.sum / static_cast<double>(v.n) : kNaN;
    f.vz_sem[b] = v.sem;
    f.density_mean[b] = iv * w.sum * inv_used;
    f.density_sem[b] = iv * w.sem;
    f.packing_mean[b] = m.vol_coef * iv * psum * inv_used;
    f.flux_mean[b] = m.mass_coef * iv * fl.sum * inv_used;
    f.flux_sem[b] = std::fabs(m.mass_coef * iv) * fl.sem;
    f.count[b] = box ? static_cast<std::int64_t>(w.sum) : m.count[b];
    f.snapshots_with_data[b] = v.n;
  }
  // covariance with the aperture-centre bin
  if (const int b00 = proto::aperture_centre_bin(f.r, f.z); b00 >= 0) {
    f.vz_cov00.resize(N);
    for (std::size_t b = 0; b < N; ++b) f.vz_cov00[b] = m.vzb.cov_of_means(b, static_cast<std::size_t>(b00));
  }
  f.snapshots_total = m.total;
  f.snapshots_used = m.used;
  f.transient_done = m.transient_done;
  f.transient_auto = m.spec.transient_time < 0;
  f.transient_end = m.transient_end;
  f.averaged_time = m.averaged_time;
  f.W = m.averaged_time > 0 ? m.crossed_mass / m.averaged_time : kNaN;
  f.W_err = m.rate.sem(0);
  f.W_grains = m.averaged_time > 0 ? static_cast<double>(m.crossed) / m.averaged_time : kNaN;
  f.W_grains_err = m.rate.sem(1);
  f.crossed = m.crossed;
  f.outside = m.outside;
  f.batch_size = m.vzb.batch_size();
  f.batches = m.vzb.batches();
  f.last_seq = static_cast<std::int64_t>(m.last_seq);
  f.gaps = m.gaps;
  return f;
}

}  // namespace siloflow::collector
