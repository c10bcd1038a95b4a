#include "siloflow/analyzer/fit.hpp"

#include <cmath>
#include <limits>

namespace siloflow::analyzer {

std::optional<LinearFit> weighted_fit(const Eigen::MatrixXd& X, const Eigen::VectorXd& y,
                                      const Eigen::MatrixXd& Sigma) {
  const auto n = X.rows(), p = X.cols();
  if (n < p || p == 0 || y.size() != n || Sigma.rows() != n || Sigma.cols() != n) return std::nullopt;
  Eigen::VectorXd w(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(Sigma(i, i) > 0) || !std::isfinite(Sigma(i, i)) || !std::isfinite(y(i))) return std::nullopt;
    w(i) = 1.0 / Sigma(i, i);
  }
  const Eigen::MatrixXd XtW = X.transpose() * w.asDiagonal();
  const Eigen::MatrixXd M = XtW * X;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(M);
  if (lu.rank() < p) return std::nullopt;
  const Eigen::MatrixXd A = lu.solve(XtW);
  LinearFit f;
  f.beta = A * y;
  f.cov = A * Sigma * A.transpose();
  const Eigen::VectorXd r = y - X * f.beta;
  f.chi2 = (r.array().square() * w.array()).sum();
  f.dof = static_cast<int>(n - p);
  return f;
}

std::optional<LinearFit> polynomial_fit(const Eigen::VectorXd& t, const Eigen::VectorXd& y,
                                        const Eigen::MatrixXd& Sigma, int degree, bool constant) {
  const int p = constant ? degree + 1 : degree;
  if (p <= 0) return std::nullopt;
  Eigen::MatrixXd X(t.size(), p);
  for (Eigen::Index i = 0; i < t.size(); ++i)
    for (int j = 0; j < p; ++j) X(i, j) = std::pow(t(i), constant ? j : j + 1);
  return weighted_fit(X, y, Sigma);
}

std::optional<LineFit> fit_line(const std::vector<double>& x, const std::vector<double>& y,
                                const std::vector<double>& sigma) {
  if (x.size() != y.size() || x.size() != sigma.size() || x.size() < 2) return std::nullopt;
  double S = 0, Sx = 0, Sxx = 0, Sy = 0, Sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!(sigma[i] > 0) || !std::isfinite(sigma[i]) || !std::isfinite(x[i]) || !std::isfinite(y[i]))
      return std::nullopt;
    const double w = 1.0 / (sigma[i] * sigma[i]);
    S += w;
    Sx += w * x[i];
    Sxx += w * x[i] * x[i];
    Sy += w * y[i];
    Sxy += w * x[i] * y[i];
  }
  const double delta = S * Sxx - Sx * Sx;
  if (!(delta > 1e-14 * S * Sxx)) return std::nullopt;  // all x equal
  LineFit f;
  f.slope = (S * Sxy - Sx * Sy) / delta;
  f.intercept = (Sxx * Sy - Sx * Sxy) / delta;
  f.var_slope = S / delta;
  f.var_intercept = Sxx / delta;
  f.cov = -Sx / delta;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double r = (y[i] - f.slope * x[i] - f.intercept) / sigma[i];
    f.chi2 += r * r;
  }
  f.dof = static_cast<int>(x.size()) - 2;
  return f;
}

double expected_chi2_per_dof(long batches) {
  if (batches <= 3) return std::numeric_limits<double>::quiet_NaN();
  const double nu = static_cast<double>(batches - 1);
  return nu / (nu - 2);
}

double expected_chi2_per_dof(const std::vector<long>& batches) {
  if (batches.empty()) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0;
  for (const long b : batches) sum += expected_chi2_per_dof(b);  // NaN if any is
  return sum / static_cast<double>(batches.size());
}

}  // namespace siloflow::analyzer
