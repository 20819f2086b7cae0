#include "symmetric_eigen.hpp"

#include <cmath>
#include <stdexcept>

namespace ghc_engine {

void SymmetricEigen::reserve(Eigen::Index n) {
  work_.resize(n, n);
  vectors_.resize(n, n);
  values_.resize(n);
}

bool SymmetricEigen::compute(const Eigen::MatrixXd& A) {
  const Eigen::Index n = A.rows();
  if (A.cols() != n || work_.rows() != n) throw std::invalid_argument("SymmetricEigen: reserve(n) for (n, n)");
  work_ = A;
  vectors_.setIdentity();
  const double scale = work_.squaredNorm();
  constexpr int kMaxSweeps = 60;
  constexpr double kTolerance = 2e-15;
  bool converged = false;
  for (int sweep = 0; sweep < kMaxSweeps && !converged; ++sweep) {
    double off = 0.0;
    for (Eigen::Index q = 1; q < n; ++q) off += work_.col(q).head(q).squaredNorm();
    // The off-diagonal part's norm within a few roundings of the matrix's (the backward error of
    // LAPACK's symmetric solvers): the diagonal then holds the eigenvalues to that accuracy. A
    // sweep past that only stirs rounding.
    converged = 2.0 * off <= kTolerance * kTolerance * scale;
    if (converged) break;
    for (Eigen::Index p = 0; p + 1 < n; ++p) {
      for (Eigen::Index q = p + 1; q < n; ++q) {
        const double apq = work_(p, q);
        if (apq == 0.0) continue;
        // The rotation J (c at (p, p) and (q, q), s at (p, q), -s at (q, p)) with
        // (J^T A J)(p, q) = 0: t = tan(angle), the smaller root of t^2 + 2 theta t - 1 = 0.
        const double theta = (work_(q, q) - work_(p, p)) / (2.0 * apq);
        const double t = (theta >= 0.0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0);
        const double s = t * c;
        for (Eigen::Index k = 0; k < n; ++k) {  // A J
          const double akp = work_(k, p), akq = work_(k, q);
          work_(k, p) = c * akp - s * akq;
          work_(k, q) = s * akp + c * akq;
        }
        for (Eigen::Index k = 0; k < n; ++k) {  // J^T (A J)
          const double apk = work_(p, k), aqk = work_(q, k);
          work_(p, k) = c * apk - s * aqk;
          work_(q, k) = s * apk + c * aqk;
        }
        work_(p, q) = work_(q, p) = 0.0;
        for (Eigen::Index k = 0; k < n; ++k) {  // V J
          const double vkp = vectors_(k, p), vkq = vectors_(k, q);
          vectors_(k, p) = c * vkp - s * vkq;
          vectors_(k, q) = s * vkp + c * vkq;
        }
      }
    }
  }
  values_ = work_.diagonal();
  return converged;
}

}  // namespace ghc_engine
