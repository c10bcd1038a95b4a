#include "siloflow/sim/neighbor_list.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "siloflow/sim/threads.hpp"

namespace siloflow::sim {

bool NeighborList::needs_rebuild(const Particles& p, int threads) const {
  const std::size_t n = p.size();
  if (x0_.size() != n || builds_ == 0) return true;
  const double lim2 = 0.25 * skin_ * skin_;
  const double* x = p.x.data();
  const double* y = p.y.data();
  const double* z = p.z.data();
  bool moved = false;
#pragma omp parallel for reduction(|| : moved) schedule(static) num_threads(threads)
  for (std::size_t i = 0; i < n; ++i) {
    const double dx = x[i] - x0_[i], dy = y[i] - y0_[i], dz = z[i] - z0_[i];
    moved = moved || (dx * dx + dy * dy + dz * dz > lim2);
  }
  return moved;
}

// Long (~90 lines) on purpose: the hot cell-list pass (bin, scan the neighbour cells, carry
// each surviving pair's history over), kept whole so the compiler sees one loop nest.
void NeighborList::build(const Particles& p, std::span<const std::uint8_t> fresh, int threads) {
  const std::size_t n = p.size();
  ++builds_;
  work_.clear();
  // keep the old list to carry the history over
  std::vector<std::uint32_t> old_offsets = std::move(offsets_);
  Array<std::uint32_t> old_partner = std::move(partner_);
  Array<Vec3> old_xi = std::move(xi_);
  const bool carry = old_offsets.size() == n + 1;

  offsets_.assign(n + 1, 0);
  partner_.clear();
  xi_.clear();
  held_.clear();
  x0_ = p.x;
  y0_ = p.y;
  z0_ = p.z;
  if (n == 0) return;

  double lo[3] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
                  std::numeric_limits<double>::max()};
  double hi[3] = {std::numeric_limits<double>::lowest(), std::numeric_limits<double>::lowest(),
                  std::numeric_limits<double>::lowest()};
  double r_max = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    lo[0] = std::min(lo[0], p.x[i]);
    hi[0] = std::max(hi[0], p.x[i]);
    lo[1] = std::min(lo[1], p.y[i]);
    hi[1] = std::max(hi[1], p.y[i]);
    lo[2] = std::min(lo[2], p.z[i]);
    hi[2] = std::max(hi[2], p.z[i]);
    r_max = std::max(r_max, p.radius[i]);
  }
  double cell = 2.0 * r_max + skin_;
  std::size_t dims[3];
  auto set_dims = [&] {
    for (int a = 0; a < 3; ++a)
      dims[a] = std::max<std::size_t>(1, static_cast<std::size_t>((hi[a] - lo[a]) / cell) + 1);
  };
  set_dims();
  // a grain far from the rest must not blow the grid up
  while (static_cast<double>(dims[0]) * dims[1] * dims[2] > 8.0 * n + 1024) {
    cell *= 1.5;
    set_dims();
  }
  const std::size_t ncell = dims[0] * dims[1] * dims[2];
  auto coord = [&](double v, int a) {
    const auto c = static_cast<std::size_t>((v - lo[a]) / cell);
    return std::min(c, dims[a] - 1);
  };
  cell_of_.resize(n);
  cell_start_.assign(ncell + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t c = (coord(p.z[i], 2) * dims[1] + coord(p.y[i], 1)) * dims[0] + coord(p.x[i], 0);
    cell_of_[i] = static_cast<std::uint32_t>(c);
    ++cell_start_[c + 1];
  }
  for (std::size_t c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
  sorted_.resize(n);
  {
    std::vector<std::uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i) sorted_[fill[cell_of_[i]]++] = static_cast<std::uint32_t>(i);
  }

  // The rows, in `threads` contiguous ranges at once: thread 0 writes partner_ and xi_,
  // the others their own part, appended after in order; a row is the same whichever
  // thread builds it, so the list is the same for any thread count.
  if (parts_.size() < static_cast<std::size_t>(threads)) parts_.resize(threads);
  std::size_t team = 1;
#pragma omp parallel num_threads(threads)
  {
    const auto t = static_cast<std::size_t>(thread_index()), T = static_cast<std::size_t>(team_size());
    const auto [row_lo, row_hi] = static_range(n, t, T);
    Array<std::uint32_t>& partner = t == 0 ? partner_ : parts_[t].partner;
    Array<Vec3>& xi = t == 0 ? xi_ : parts_[t].xi;
    partner.clear();
    xi.clear();
    std::vector<std::uint32_t> found;
    for (std::size_t i = row_lo; i < row_hi; ++i) {
      const std::size_t c = cell_of_[i];
      const std::size_t cx = c % dims[0], cy = (c / dims[0]) % dims[1], cz = c / (dims[0] * dims[1]);
      found.clear();
      for (std::size_t zz = cz > 0 ? cz - 1 : 0; zz <= std::min(cz + 1, dims[2] - 1); ++zz)
        for (std::size_t yy = cy > 0 ? cy - 1 : 0; yy <= std::min(cy + 1, dims[1] - 1); ++yy)
          for (std::size_t xx = cx > 0 ? cx - 1 : 0; xx <= std::min(cx + 1, dims[0] - 1); ++xx) {
            const std::size_t cc = (zz * dims[1] + yy) * dims[0] + xx;
            for (std::uint32_t s = cell_start_[cc]; s < cell_start_[cc + 1]; ++s) {
              const std::uint32_t j = sorted_[s];
              if (j <= i) continue;
              const double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j], dz = p.z[i] - p.z[j];
              const double cut = p.radius[i] + p.radius[j] + skin_;
              if (dx * dx + dy * dy + dz * dz < cut * cut) found.push_back(j);
            }
          }
      std::sort(found.begin(), found.end());
      const bool drop_i = !fresh.empty() && fresh[i];
      std::uint32_t k_old = carry ? old_offsets[i] : 0;
      const std::uint32_t k_old_end = carry ? old_offsets[i + 1] : 0;
      for (const std::uint32_t j : found) {
        Vec3 h{};
        while (k_old < k_old_end && old_partner[k_old] < j) ++k_old;
        if (k_old < k_old_end && old_partner[k_old] == j && !drop_i && !(!fresh.empty() && fresh[j])) h = old_xi[k_old];
        partner.push_back(j);
        xi.push_back(h);
      }
      offsets_[i + 1] = static_cast<std::uint32_t>(partner.size());  // within the part
    }
    if (t == 0) team = T;
  }
  // the parts after the first, appended in order, their rows' offsets moved on
  for (std::size_t t = 1; t < team; ++t) {
    const auto [row_lo, row_hi] = static_range(n, t, team);
    const auto base = static_cast<std::uint32_t>(partner_.size());
    for (std::size_t i = row_lo; i < row_hi; ++i) offsets_[i + 1] += base;
    partner_.insert(partner_.end(), parts_[t].partner.begin(), parts_[t].partner.end());
    xi_.insert(xi_.end(), parts_[t].xi.begin(), parts_[t].xi.end());
  }
  mark_held();
}

void NeighborList::mark_held() {
  held_.resize(xi_.size());
  for (std::size_t k = 0; k < xi_.size(); ++k)
    held_[k] = (xi_[k].x != 0.0 || xi_[k].y != 0.0 || xi_[k].z != 0.0) ? Held::maybe : Held::no;
}

void NeighborList::permute(const std::vector<std::uint32_t>& new_of_old) {
  const std::size_t n = owners();
  work_.clear();
  if (new_of_old.size() != n) return;  // never built for these grains: nothing to carry
  std::vector<std::uint32_t> offsets(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = offsets_[i]; k < offsets_[i + 1]; ++k)
      ++offsets[std::min(new_of_old[i], new_of_old[partner_[k]]) + 1];
  for (std::size_t i = 0; i < n; ++i) offsets[i + 1] += offsets[i];
  std::vector<std::uint32_t> fill(offsets.begin(), offsets.end() - 1);
  Array<std::uint32_t> partner(partner_.size());
  Array<Vec3> xi(xi_.size());
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = offsets_[i]; k < offsets_[i + 1]; ++k) {
      const std::uint32_t a = new_of_old[i], b = new_of_old[partner_[k]];
      const std::uint32_t e = fill[std::min(a, b)]++;
      partner[e] = std::max(a, b);
      xi[e] = a < b ? xi_[k] : -xi_[k];  // the history of the pair seen from its other grain
    }
  // rows sorted by partner, as build() leaves them (the history carry-over merges on it)
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = offsets[i] + 1; k < offsets[i + 1]; ++k)
      for (std::uint32_t m = k; m > offsets[i] && partner[m - 1] > partner[m]; --m) {
        std::swap(partner[m - 1], partner[m]);
        std::swap(xi[m - 1], xi[m]);
      }
  offsets_ = std::move(offsets);
  partner_ = std::move(partner);
  xi_ = std::move(xi);
  mark_held();
  for (auto* v : {&x0_, &y0_, &z0_}) {
    Array<double> out(v->size());
    for (std::size_t i = 0; i < v->size(); ++i) out[new_of_old[i]] = (*v)[i];
    v->swap(out);
  }
}

void NeighborList::compact(const std::vector<std::uint8_t>& keep) {
  const std::size_t n = owners();
  work_.clear();
  std::vector<std::uint32_t> new_index(n);
  std::uint32_t w = 0;
  for (std::size_t i = 0; i < n; ++i) new_index[i] = keep[i] ? w++ : 0;
  std::vector<std::uint32_t> offsets(w + 1, 0);
  std::size_t e = 0;
  std::uint32_t o = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!keep[i]) continue;
    for (std::uint32_t k = offsets_[i]; k < offsets_[i + 1]; ++k) {
      if (!keep[partner_[k]]) continue;
      partner_[e] = new_index[partner_[k]];
      xi_[e] = xi_[k];
      ++e;
    }
    x0_[o] = x0_[i];
    y0_[o] = y0_[i];
    z0_[o] = z0_[i];
    offsets[++o] = static_cast<std::uint32_t>(e);
  }
  partner_.resize(e);
  xi_.resize(e);
  mark_held();
  x0_.resize(w);
  y0_.resize(w);
  z0_.resize(w);
  offsets_ = std::move(offsets);
}

NeighborList::State NeighborList::state() const { return State{offsets_, partner_, xi_, x0_, y0_, z0_, builds_}; }

const std::vector<std::uint64_t>& NeighborList::work(const Particles& p) {
  const std::size_t n = owners();
  if (work_.size() == n + 1) return work_;
  work_.assign(n + 1, 0);
  const double* r = p.radius.data();
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t w = 0;
    for (std::uint32_t k = offsets_[i]; k < offsets_[i + 1]; ++k) {
      const std::uint32_t j = partner_[k];
      const double dx = x0_[i] - x0_[j], dy = y0_[i] - y0_[j], dz = z0_[i] - z0_[j];
      const double c = r[i] + r[j];
      w += 1 + (dx * dx + dy * dy + dz * dz < c * c ? kTouchCost : 0);
    }
    work_[i + 1] = work_[i] + w;
  }
  return work_;
}

void NeighborList::restore(State s) {
  work_.clear();
  offsets_ = std::move(s.offsets);
  partner_ = std::move(s.partner);
  xi_ = std::move(s.xi);
  mark_held();
  x0_ = std::move(s.x0);
  y0_ = std::move(s.y0);
  z0_ = std::move(s.z0);
  builds_ = s.builds;
}

std::size_t NeighborList::gather_touching(const Particles& p, std::size_t i, std::uint32_t& k, std::size_t hi,
                                          ContactBatch& b, const GrainSizes& sizes) {
  static_assert(sizeof(Held) == 1 && static_cast<int>(Held::maybe) == 1);
  const ListRows rows{offsets_.data(), partner_.data(), partner_.size(), reinterpret_cast<std::uint8_t*>(held_.data()),
                      xi_.data()};
  return siloflow::sim::gather_touching(p, rows, i, k, hi, b, sizes);
}

}  // namespace siloflow::sim
