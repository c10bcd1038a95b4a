#include "siloflow/sim/deposit.hpp"

#include <algorithm>
#include <bit>
#include <climits>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

namespace siloflow::sim {
namespace {

// Grains placed so far, bucketed in cubic cells of side c (one layer of cells in y in 2D);
// the layers in z grow as the packing does.
class Cells {
 public:
  Cells(double half_width, double c, bool q2) : c_(c), x0_(-half_width), nx_(int(std::ceil(2 * half_width / c)) + 1) {
    ny_ = q2 ? 1 : nx_;
    y0_ = q2 ? -0.5 * c : -half_width;
    top_.assign(std::size_t(nx_) * ny_, -1);
  }
  int ix(double x) const { return std::clamp(int(std::floor((x - x0_) / c_)), 0, nx_ - 1); }
  int iy(double y) const { return std::clamp(int(std::floor((y - y0_) / c_)), 0, ny_ - 1); }
  int iz(double z) const { return int(std::clamp(std::floor(z / c_), 0.0, 1e9)); }
  double c() const { return c_; }
  // the highest occupied layer in the columns within one cell of (x, y); -1: none
  int top_near(double x, double y) const {
    const int a = ix(x), b = iy(y);
    int hi = -1;
    for (int yy = std::max(b - 1, 0); yy <= std::min(b + 1, ny_ - 1); ++yy)
      for (int xx = std::max(a - 1, 0); xx <= std::min(a + 1, nx_ - 1); ++xx)
        hi = std::max(hi, top_[std::size_t(yy) * nx_ + xx]);
    return hi;
  }
  int layers() const { return int(head_.size() / (std::size_t(nx_) * ny_)); }
  std::int32_t head(int x, int y, int z) const {
    return z < layers() ? head_[(std::size_t(z) * ny_ + y) * nx_ + x] : -1;
  }
  std::int32_t next(std::int32_t g) const { return next_[std::size_t(g)]; }

  void insert(std::int32_t g, double x, double y, double z) {
    const int a = ix(x), b = iy(y), k = iz(z);
    while (k >= layers()) head_.resize(head_.size() + std::size_t(nx_) * ny_, -1);
    if (next_.size() <= std::size_t(g)) next_.resize(std::size_t(g) + 1, -1);
    std::int32_t& h = head_[(std::size_t(k) * ny_ + b) * nx_ + a];
    next_[std::size_t(g)] = h;
    h = g;
    int& t = top_[std::size_t(b) * nx_ + a];
    t = std::max(t, k);
  }

  // every grain in the cells within one cell of (x, y) and layers [z_lo, z_hi]
  template <class F> void near(double x, double y, int z_lo, int z_hi, F&& f) const {
    const int a = ix(x), b = iy(y);
    for (int k = std::max(z_lo, 0); k <= std::min(z_hi, layers() - 1); ++k)
      for (int yy = std::max(b - 1, 0); yy <= std::min(b + 1, ny_ - 1); ++yy)
        for (int xx = std::max(a - 1, 0); xx <= std::min(a + 1, nx_ - 1); ++xx)
          for (std::int32_t g = head(xx, yy, k); g >= 0; g = next(g)) f(g);
  }

 private:
  double c_, x0_, y0_ = 0.0;
  int nx_, ny_ = 1;
  std::vector<std::int32_t> head_, next_;
  std::vector<int> top_;
};

struct Placed {
  std::vector<double> x, y, z, r;
  Vec3 at(std::int32_t j) const { return {x[std::size_t(j)], y[std::size_t(j)], z[std::size_t(j)]}; }
};

// What a centre c of radius r may touch: grain j >= 0, the floor (kFloor) or the side wall
// (kWall; 2D: the wall on c's side).
constexpr std::int32_t kFloor = -1, kWall = -2;

struct Geometry {
  const Placed& g;
  double H;
  bool q2;
  // gap between c and what k is (negative: overlap) and the normal pointing to c
  double gap(std::int32_t k, const Vec3& c, double r) const {
    if (k == kFloor) return c.z - r;
    if (k == kWall) return (H - r) - (q2 ? std::fabs(c.x) : std::hypot(c.x, c.y));
    return norm(c - g.at(k)) - (r + g.r[std::size_t(k)]);
  }
  Vec3 normal(std::int32_t k, const Vec3& c) const {
    if (k == kFloor) return {0, 0, 1};
    if (k == kWall) {
      if (q2) return {c.x > 0 ? -1.0 : 1.0, 0, 0};
      const double rho = std::hypot(c.x, c.y);
      return {-c.x / rho, -c.y / rho, 0};
    }
    const Vec3 d = c - g.at(k);
    return d * (1.0 / norm(d));
  }
  // moves c onto the surface gap(k) = 0 along the normal
  void touch(std::int32_t k, Vec3& c, double r) const {
    if (k == kFloor) {
      c.z = r;
    } else if (k == kWall) {
      const double reach = H - r;
      if (q2) {
        c.x = std::copysign(reach, c.x);
      } else {
        const double rho = std::hypot(c.x, c.y);
        c.x *= reach / rho;
        c.y *= reach / rho;
      }
    } else {
      const Vec3 x = g.at(k), d = c - x;
      c = x + d * ((r + g.r[std::size_t(k)]) / norm(d));
    }
  }
};

// Solves the m x m system a mu = b (m <= 3) by Cramer's rule; false if singular.
bool solve(int m, const double a[3][3], const double b[3], double mu[3]) {
  if (m == 1) {
    if (std::fabs(a[0][0]) < 1e-14) return false;
    mu[0] = b[0] / a[0][0];
    return true;
  }
  if (m == 2) {
    const double det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if (std::fabs(det) < 1e-12) return false;
    mu[0] = (b[0] * a[1][1] - a[0][1] * b[1]) / det;
    mu[1] = (a[0][0] * b[1] - b[0] * a[1][0]) / det;
    return true;
  }
  auto det3 = [](const double q[3][3]) {
    return q[0][0] * (q[1][1] * q[2][2] - q[1][2] * q[2][1]) - q[0][1] * (q[1][0] * q[2][2] - q[1][2] * q[2][0]) +
           q[0][2] * (q[1][0] * q[2][1] - q[1][1] * q[2][0]);
  };
  const double det = det3(a);
  if (std::fabs(det) < 1e-10) return false;
  for (int c = 0; c < 3; ++c) {
    double q[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) q[i][j] = j == c ? b[i] : a[i][j];
    mu[c] = det3(q) / det;
  }
  return true;
}

// The steepest way down that keeps every contact n_k: the projection of -z onto the cone
// {t : t . n_k >= 0}. By Moreau's decomposition -z = t - sum_k mu_k n_k with mu >= 0 and
// t . n_k = 0 where mu_k > 0; the subsets of the (at most four) contacts are tried until
// one satisfies those conditions. `load[k]` is set where the contact carries load (mu > 0):
// the others lift off. t = 0: at rest, -z balanced by the supports.
Vec3 descent(const std::vector<Vec3>& n, std::vector<char>& load) {
  const Vec3 g{0, 0, -1};
  const int m = int(n.size());
  load.assign(n.size(), 0);
  bool free = true;  // every contact lifts off: a free fall
  for (int i = 0; i < m; ++i) free = free && dot(g, n[std::size_t(i)]) > -1e-12;
  if (free) return g;
  for (unsigned mask = 1; mask < (1u << m); ++mask) {
    if (std::popcount(mask) > 3) continue;  // at most three independent normals in 3D
    int idx[3], k = 0;
    for (int i = 0; i < m; ++i)
      if (mask & (1u << i)) idx[k++] = i;
    double a[3][3], b[3], mu[3];
    for (int i = 0; i < k; ++i) {
      b[i] = -dot(n[std::size_t(idx[i])], g);  // n_i . (sum mu_j n_j) = n_i . (t - g), t . n_i = 0
      for (int j = 0; j < k; ++j) a[i][j] = dot(n[std::size_t(idx[i])], n[std::size_t(idx[j])]);
    }
    if (!solve(k, a, b, mu)) continue;
    bool ok = true;
    Vec3 t = g;
    for (int i = 0; i < k; ++i) {
      ok = ok && mu[i] > 0.0;
      t += n[std::size_t(idx[i])] * mu[i];
    }
    for (int i = 0; ok && i < m; ++i) ok = dot(t, n[std::size_t(i)]) > -1e-12;
    if (!ok) continue;
    for (int i = 0; i < k; ++i) load[std::size_t(idx[i])] = 1;
    return t;
  }
  return Vec3{};  // no subset fits (degenerate normals): taken as a rest
}

}  // namespace

// Long (~100 lines) on purpose: one grain's drop and roll read top to bottom, sharing the
// cells, the candidates and the contacts.
Particles deposit_silo(const SimSpec& s, std::mt19937_64& rng, const std::function<void(std::int64_t)>& progress) {
  if (s.geometry.kind != GeometryKind::silo)
    throw std::invalid_argument("geometry.kind: the deposition needs a silo; give io.init_file for floor or none");
  const bool q2 = s.geometry.dim == 2;
  const double d = s.particles.diameter, p = s.particles.polydispersity;
  const double r_max = 0.5 * d * (1.0 + p);
  const double H = s.silo_radius();
  if (H <= r_max) throw std::invalid_argument("geometry.silo_radius_d: silo too narrow for one grain");
  const double margin = 0.5 * d;           // the candidates' reach beyond contact
  Cells cells(H, 2 * r_max + margin, q2);  // the cells around a centre's hold all its candidates
  Placed g;
  const Geometry geo{g, H, q2};
  const double h_max = 0.05 * d, h_min = 1e-9 * d;
  std::uniform_real_distribution<double> u(-1.0, 1.0);

  const std::int64_t n = s.particles.count;
  for (auto* v : {&g.x, &g.y, &g.z, &g.r}) v->reserve(std::size_t(n));
  std::vector<std::int32_t> cand, touching;
  std::vector<Vec3> normals;
  std::vector<char> load;
  for (std::int64_t k = 0; k < n; ++k) {
    const double r = 0.5 * d * (1.0 + p * u(rng));
    const double reach = H - r;
    Vec3 c{reach * u(rng), 0.0, 0.0};
    if (!q2) {
      do {
        c.x = reach * u(rng);
        c.y = reach * u(rng);
      } while (c.x * c.x + c.y * c.y > reach * reach);
    }
    // a fall straight down from height `from`: the highest first contact below, or the floor
    auto fall = [&](double from) {
      double land = r;
      std::int32_t hit = kFloor;
      const int hi = std::min(cells.top_near(c.x, c.y), cells.iz(from) + 1);
      // a grain in layer z has its centre below (z + 1) c and lands others at most r + r_max above it
      for (int z = hi; z >= 0 && (z + 1) * cells.c() + r + r_max > land; --z)
        cells.near(c.x, c.y, z, z, [&](std::int32_t j) {
          const double dx = c.x - g.x[std::size_t(j)], dy = c.y - g.y[std::size_t(j)], need = r + g.r[std::size_t(j)];
          const double h2 = dx * dx + dy * dy;
          if (h2 >= need * need) return;
          const double at = g.z[std::size_t(j)] + std::sqrt(need * need - h2);
          if (at < from - 1e-10 * d && at > land) {  // below: not the contact it rolls off
            land = at;
            hit = j;
          }
        });
      c.z = land;
      touching.assign(1, hit);
    };
    fall(1e300);
    // the roll: along the steepest way down that keeps the loaded contacts, in moves of at
    // most h_max, each put back on its contacts; a move that would overlap something is cut
    // (bisection) where it first touches, and that becomes a contact
    Vec3 at{1e300, 0, 0};
    double h = h_max;
    for (int it = 0; it < 10000; ++it) {
      if (std::find(touching.begin(), touching.end(), kFloor) != touching.end()) break;  // on the floor
      normals.clear();
      for (std::int32_t t : touching) normals.push_back(geo.normal(t, c));
      const Vec3 t = descent(normals, load);
      if (norm(t) < 1e-9) break;  // at rest
      // the contacts kept: those that carry load, and those the way down only grazes (it
      // would curve into them); the others lift off
      std::size_t w = 0;
      for (std::size_t i = 0; i < touching.size(); ++i)
        if (load[i] || dot(t, normals[i]) < 1e-7 * norm(t)) touching[w++] = touching[i];
      touching.resize(w);
      if (touching.empty()) {  // rolled off: falls again
        fall(c.z);
        continue;
      }
      if (norm(c - at) > 0.5 * margin - 2 * h_max) {
        at = c;
        cand.clear();
        const int z0 = cells.iz(c.z);
        cells.near(c.x, c.y, z0 - 1, z0 + 1, [&](std::int32_t j) {
          if (norm(c - g.at(j)) < r + g.r[std::size_t(j)] + margin) cand.push_back(j);
        });
        cand.push_back(kWall);
        cand.push_back(kFloor);
      }
      const Vec3 dir = t * (1.0 / norm(t));
      auto moved = [&](double len) {
        Vec3 q = c + dir * len;
        // back on every contact: Newton's minimum-norm corrections q -= N^T (N N^T)^-1 gap
        // (alternating projections crawl where two normals are nearly opposite: a grain
        // wedged between a grain and the wall)
        const int m = int(std::min<std::size_t>(touching.size(), 3));
        for (int iter = 0; iter < 30; ++iter) {
          double a[3][3], b[3], mu[3], off = 0.0;
          Vec3 nn[3];
          for (int i = 0; i < m; ++i) {
            nn[i] = geo.normal(touching[std::size_t(i)], q);
            b[i] = geo.gap(touching[std::size_t(i)], q, r);
            off = std::max(off, std::fabs(b[i]));
          }
          if (off < 1e-13 * d) break;
          for (int i = 0; i < m; ++i)
            for (int j = 0; j < m; ++j) a[i][j] = dot(nn[i], nn[j]);
          if (!solve(m, a, b, mu)) {
            for (std::int32_t k2 : touching) geo.touch(k2, q, r);
            continue;
          }
          for (int i = 0; i < m; ++i) q -= nn[i] * mu[i];
        }
        return q;
      };
      auto first_overlap = [&](const Vec3& q) {
        std::int32_t worst = INT32_MIN;
        double most = -1e-12 * d;
        for (std::int32_t k2 : cand)
          if (std::find(touching.begin(), touching.end(), k2) == touching.end()) {
            const double gp = geo.gap(k2, q, r);
            if (gp < most) {
              most = gp;
              worst = k2;
            }
          }
        return worst;
      };
      Vec3 q = moved(h);
      if (first_overlap(q) != INT32_MIN) {  // cut the move where it first touches
        double lo = 0.0, hi = h;
        for (int b = 0; b < 50 && hi - lo > 1e-13 * d; ++b) {
          const double mid = 0.5 * (lo + hi);
          (first_overlap(moved(mid)) == INT32_MIN ? lo : hi) = mid;
        }
        q = moved(lo);
        const std::int32_t hit = first_overlap(moved(hi));
        if (q.z < c.z) c = q;
        if (hit != INT32_MIN) touching.push_back(hit);
        h = h_max;
        continue;
      }
      if (q.z >= c.z) {  // the path bottoms out within the move
        h *= 0.5;
        if (h < h_min) break;
        continue;
      }
      c = q;
      h = std::min(2 * h, h_max);
    }
    const auto j = static_cast<std::int32_t>(g.x.size());
    g.x.push_back(c.x);
    g.y.push_back(c.y);
    g.z.push_back(c.z);
    g.r.push_back(r);
    cells.insert(j, c.x, c.y, c.z);
    if (progress && (k + 1) % 4096 == 0) progress(k + 1);
  }
  if (progress) progress(n);

  Particles out;
  for (std::size_t i = 0; i < g.x.size(); ++i)
    out.add(static_cast<std::int64_t>(i), Vec3{g.x[i], g.y[i], g.z[i]}, Vec3{}, Vec3{}, g.r[i],
            s.material.particle.density);
  return out;
}

}  // namespace siloflow::sim
