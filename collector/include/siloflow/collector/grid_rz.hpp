#pragma once
// The (r, z) bin grid of one run and the box kernel's bin membership
// (SPEC section 1). Internal to the collector; RunAccumulator uses it.
//
// Geometry (lengths in metres, d = RunInfo::d):
//   z = height above the aperture plane; r = sqrt(x^2 + y^2) in 3D,
//   r = |x| in quasi-2D (y = 0).
//   s = spacing_d d. r centres r_i = i s, i = 0 .. n_r-1, the last <= r_max
//   (r_max = r_max_d d, or RunInfo::silo_radius when r_max_d = 0).
//   z centres z_k = z_min + k s, the last <= z_max (z_max = z_max_d d, or
//   max(4 R, 10 d) when z_max_d = 0, R = RunInfo::aperture_radius).
//   Box windows: h_r = r_window_d d / 2, h_z = z_window_d d / 2, where
//   z_window_d = 0 means the paper's dh (d in 3D, 1.5 d in 2D). A grain with
//   centre (r', z') is in bin (i, k) iff
//       r_i - h_r <= r' < r_i + h_r   and   z_k - h_z <= z' < z_k + h_z,
//   the edges evaluated in double exactly as written (lo_i = r_i - h_r,
//   hi_i = r_i + h_r), so a brute-force loop over bins agrees bit for bit.
//   Bin volumes (box): 3D annulus V = pi ((r_i + h_r)^2 - max(r_i - h_r, 0)^2) 2 h_z;
//   2D (per unit area of the y = 0 plane, both sides of the slot axis)
//   V = 2 ((r_i + h_r) - max(r_i - h_r, 0)) 2 h_z.
//
// Fast membership without looping over bins: on each axis the distinct window
// edges e_0 < e_1 < ... < e_{m-1} (all lo_i and hi_i, sorted, duplicates
// removed) cut the line into elementary cells [e_j, e_{j+1}). All points of one
// cell lie in exactly the same windows, and window i is the union of the cells
// from the one starting at lo_i up to the one ending at hi_i. So a grain is
// added to one (r cell, z cell) accumulator (O(1) per grain, whatever the
// overlap), and each bin's sums are the sums over its cells (O(bins x cells
// per window) per snapshot). A cell is found by a uniform lookup table over
// [e_0, e_{m-1}] followed by exact comparisons with the edges (the table only
// gives a starting guess; the comparisons decide), so rounding in the table
// index never changes the answer. Cells inside no window (gaps when the window
// is narrower than the spacing, and everything past the last edge) have no
// index: a grain there is outside the binned region.
#include <cstdint>
#include <vector>

namespace siloflow::collector {

class BinAxis {
 public:
  BinAxis() = default;
  // n centres origin + i * spacing, windows [c_i - half, c_i + half).
  BinAxis(double origin, double spacing, int n, double half);

  int size() const { return static_cast<int>(centres_.size()); }
  const std::vector<double>& centres() const { return centres_; }
  double spacing() const { return spacing_; }
  double half() const { return half_; }
  double lo(int i) const { return centres_[i] - half_; }
  double hi(int i) const { return centres_[i] + half_; }

  // Index (0 .. cells()-1) of the covered elementary cell holding x, or -1 when
  // x lies in no window (or is NaN).
  int cell(double x) const {
    const double t = (x - e0_) * inv_delta_;
    if (!(t >= 0.0 && t < t_end_)) return -1;
    int j = table_[static_cast<std::size_t>(t)];
    j += x >= edges_[j + 1];         // the common single step, without a branch
    while (x >= edges_[j + 1]) ++j;  // rare: edges_ ends with +inf
    while (x < edges_[j]) --j;       // rare (rounding of t): edges_[0] = e_0 <= x here
    return cell_index_[j];
  }
  int cells() const { return ncells_; }
  // Window i is the union of covered cells [cell_begin(i), cell_end(i)).
  int cell_begin(int i) const { return cell_begin_[i]; }
  int cell_end(int i) const { return cell_end_[i]; }

 private:
  std::vector<double> centres_;
  double spacing_ = 0, half_ = 0;
  std::vector<double> edges_;    // e_0 .. e_{m-1}, +inf
  std::vector<int> cell_index_;  // elementary cell j -> covered cell index or -1
  std::vector<int> table_;       // lookup slot -> an elementary cell near it
  std::vector<int> cell_begin_, cell_end_;
  double e0_ = 0, inv_delta_ = 0, t_end_ = 0;
  int ncells_ = 0;
};

// Box bin volume [m^3] (3D) or area [m^2] (2D) of an r bin centred at rc.
double box_bin_volume(int dim, double rc, double h_r, double h_z);

}  // namespace siloflow::collector
