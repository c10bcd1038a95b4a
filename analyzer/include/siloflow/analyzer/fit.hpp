#pragma once
// Linear least squares with honest errors.
//
// weighted_fit: the model y = X beta (X: n x p design matrix) fitted by weighted
// least squares with weights w_i = 1 / Sigma_ii, where Sigma is the covariance
// matrix of the data y (it may have off-diagonal terms: overlapping bins share
// grains). The estimate and its covariance are
//     beta = A y,   A = (X^T W X)^{-1} X^T W,   Cov(beta) = A Sigma A^T
// (the "sandwich": exact for any Sigma, and equal to (X^T W X)^{-1} when Sigma is
// diagonal). chi2 = sum_i w_i (y_i - (X beta)_i)^2 uses the diagonal only, so
// it is a goodness-of-fit guide, exact for independent data; dof = n - p.
//
// fit_line: y_i = a x_i + b with independent errors sigma_i, the closed form of
// the same estimator (S = sum w, Sx = sum w x, Sxx = sum w x^2, Delta =
// S Sxx - Sx^2; var a = S / Delta, var b = Sxx / Delta, cov = -Sx / Delta).
//
// All return std::nullopt when the data cannot determine the parameters (fewer
// points than parameters, a singular design, a non-positive variance).
#include <Eigen/Dense>
#include <optional>
#include <vector>

namespace siloflow::analyzer {

struct LinearFit {
  Eigen::VectorXd beta;
  Eigen::MatrixXd cov;
  double chi2 = 0;
  int dof = 0;
};

std::optional<LinearFit> weighted_fit(const Eigen::MatrixXd& X, const Eigen::VectorXd& y, const Eigen::MatrixXd& Sigma);

// Polynomial in t of the given degree (beta_j multiplies t^j), with or without
// the constant term (without: the model passes through 0 at t = 0; beta_0 then
// multiplies t^1).
std::optional<LinearFit> polynomial_fit(const Eigen::VectorXd& t, const Eigen::VectorXd& y,
                                        const Eigen::MatrixXd& Sigma, int degree, bool constant = true);

struct LineFit {
  double slope = 0, intercept = 0;
  double var_slope = 0, var_intercept = 0, cov = 0;
  double chi2 = 0;
  int dof = 0;
};
std::optional<LineFit> fit_line(const std::vector<double>& x, const std::vector<double>& y,
                                const std::vector<double>& sigma);

// What chi2/dof is on average when the model is right and every error is right,
// but each error was estimated by batch means from `batches` batches (nu =
// batches - 1 degrees of freedom). A residual over its estimated error is then a
// Student t variable, E[t^2] = nu / (nu - 2), so chi2/dof ~ (B - 1) / (B - 3),
// not 1: 1.4 for 8 batches, 1.15 for 16. NaN when batches <= 3 (the mean of t^2
// does not exist). For several points, the mean over their batch counts.
double expected_chi2_per_dof(long batches);
double expected_chi2_per_dof(const std::vector<long>& batches);

}  // namespace siloflow::analyzer
