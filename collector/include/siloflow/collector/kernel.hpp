#pragma once
// Smooth coarse-graining kernels of the collector (BinningSpec::kernel = lucy or
// gaussian; "box" is the paper's bins, see grid_rz.hpp). Internal.
//
// A kernel weighs a grain at (r', z') for the bin centred at (r_c, z_c) by
// phi(dist), dist = |(r', z') - (r_c, z_c)| in the (r, z) plane, with phi(0) = 1:
//   lucy:     phi = (1 + 3q)(1 - q)^3 for q = dist / c < 1, else 0 (c = kernel_width_d d);
//   gaussian: phi = exp(-q^2 / 2), q = dist / sigma, cut to 0 for q >= 3
//             (sigma = kernel_width_d d).
// Per snapshot and bin: v_z = sum(phi_i v_z,i) / sum(phi_i) (defined when
// sum(phi_i) > 0), number density = sum(phi_i) / V_eff(r_c), mass-flux density
// = sum(phi_i m_i v_z,i) / V_eff(r_c), packing = sum(phi_i vol_i) / V_eff(r_c).
// V_eff(r_c) = integral of phi(|(r, z) - (r_c, 0)|) over r >= 0 with the
// measure 2 pi r dr dz (3D) or 2 dr dz (2D: number per unit area of the y = 0
// plane, grains on both sides of the slot axis), so a uniform density n0 gives
// E[sum phi_i] = n0 V_eff exactly, the axis included (no grain has r' < 0).
// V_eff is computed once per r_c: in polar coordinates (rho, theta) about the
// centre the theta integral is analytic,
//   3D: A(rho) = 4 pi^2 r_c                                  if rho <= r_c,
//             = 2 pi (2 t0 r_c + 2 rho sin t0), t0 = acos(-r_c / rho)  else;
//   2D: A(rho) = 4 pi if rho <= r_c, else 4 t0;
// and V_eff = integral_0^support phi(rho) rho A(rho) d rho by composite Simpson,
// split at rho = r_c, with rho = r_c + u^2 on the outer part to remove the
// square-root behaviour of t0 at rho = r_c.
#include <string>

namespace siloflow::collector {

enum class KernelKind { box, lucy, gaussian };

KernelKind kernel_kind(const std::string& name);  // throws std::invalid_argument
const char* kernel_name(KernelKind k);

struct SmoothKernel {
  KernelKind kind = KernelKind::lucy;
  double width = 0;    // lucy: c; gaussian: sigma [m]
  double support = 0;  // lucy: c; gaussian: 3 sigma [m]

  SmoothKernel() = default;
  SmoothKernel(KernelKind k, double w);

  // phi at squared distance dist2; 0 outside the support.
  double phi2(double dist2) const;
};

// V_eff(r_c) as above [m^3] (3D) or [m^2] (2D).
double effective_volume(const SmoothKernel& k, double rc, int dim, int intervals = 1024);

}  // namespace siloflow::collector
