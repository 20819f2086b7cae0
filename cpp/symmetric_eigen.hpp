// Eigenvalues and eigenvectors of a small symmetric matrix without a heap allocation: the cyclic
// Jacobi method (Golub and Van Loan, "Matrix Computations", 4th ed., section 8.5), used by the
// tick when W is singular. Eigen's SelfAdjointEigenSolver allocates a work vector per call.
#pragma once

#include <Eigen/Dense>

namespace ghc_engine {

class SymmetricEigen {
 public:
  /// Sizes the buffers for (n, n) matrices.
  void reserve(Eigen::Index n);
  /// A = V diag(lambda) V^T for a symmetric A (both triangles read); eigenvalues unordered.
  /// Returns false if the sweeps did not converge (not expected: the method converges
  /// quadratically, and the sweep limit is many times what a 7 x 7 matrix needs).
  bool compute(const Eigen::MatrixXd& A);
  const Eigen::VectorXd& eigenvalues() const { return values_; }
  const Eigen::MatrixXd& eigenvectors() const { return vectors_; }

 private:
  Eigen::MatrixXd work_, vectors_;
  Eigen::VectorXd values_;
};

}  // namespace ghc_engine
