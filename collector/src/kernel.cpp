#include "siloflow/collector/kernel.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace siloflow::collector {

KernelKind kernel_kind(const std::string& name) {
  if (name == "box") return KernelKind::box;
  if (name == "lucy") return KernelKind::lucy;
  if (name == "gaussian") return KernelKind::gaussian;
  throw std::invalid_argument("collect.kernel = " + name + ": must be one of box, lucy, gaussian");
}

const char* kernel_name(KernelKind k) {
  switch (k) {
    case KernelKind::box: return "box";
    case KernelKind::lucy: return "lucy";
    case KernelKind::gaussian: return "gaussian";
  }
  return "?";
}

SmoothKernel::SmoothKernel(KernelKind k, double w) : kind(k), width(w) {
  if (k == KernelKind::box) throw std::invalid_argument("SmoothKernel: box is not a smooth kernel");
  if (!(w > 0)) throw std::invalid_argument("SmoothKernel: width must be > 0");
  support = k == KernelKind::lucy ? w : 3 * w;
}

double SmoothKernel::phi2(double dist2) const {
  if (!(dist2 < support * support)) return 0.0;
  if (kind == KernelKind::lucy) {
    const double q = std::sqrt(dist2) / width;
    const double u = 1 - q;
    return (1 + 3 * q) * u * u * u;
  }
  return std::exp(-0.5 * dist2 / (width * width));
}

namespace {
// theta integral of the measure around a circle of radius rho about (rc, 0).
double angular(double rho, double rc, int dim) {
  constexpr double pi = std::numbers::pi;
  if (rho <= rc) return dim == 3 ? 4 * pi * pi * rc : 4 * pi;
  const double t0 = std::acos(std::clamp(-rc / rho, -1.0, 1.0));
  return dim == 3 ? 2 * pi * (2 * t0 * rc + 2 * rho * std::sin(t0)) : 4 * t0;
}

template <class F> double simpson(F f, double a, double b, int n) {
  if (!(b > a)) return 0.0;
  if (n % 2) ++n;
  const double h = (b - a) / n;
  double s = f(a) + f(b);
  for (int i = 1; i < n; ++i) s += (i % 2 ? 4 : 2) * f(a + i * h);
  return s * h / 3;
}
}  // namespace

double effective_volume(const SmoothKernel& k, double rc, int dim, int intervals) {
  const double S = k.support;
  // phi inside the support, continued to rho = S (the gaussian's cut is a jump)
  auto phi = [&](double rho) {
    if (k.kind == KernelKind::lucy) {
      const double q = std::min(rho / k.width, 1.0), u = 1 - q;
      return (1 + 3 * q) * u * u * u;
    }
    return std::exp(-0.5 * rho * rho / (k.width * k.width));
  };
  auto g = [&](double rho) { return phi(rho) * rho * angular(rho, rc, dim); };
  const double inner_end = std::min(rc, S);
  double v = simpson(g, 0.0, inner_end, intervals);
  if (rc < S) {
    // rho = rc + u^2, d rho = 2 u du
    auto gu = [&](double u) { return g(rc + u * u) * 2 * u; };
    v += simpson(gu, 0.0, std::sqrt(S - rc), intervals);
  }
  return v;
}

}  // namespace siloflow::collector
