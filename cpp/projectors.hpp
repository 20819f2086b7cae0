// Algorithms 1 and 2 of the paper: the generalized projectors of every task.
#pragma once

#include <Eigen/Dense>
#include <vector>

namespace ghc_engine {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// The work arrays of `generalized_projectors`, sized once for n joints and nt tasks.
struct ProjectorWork {
  MatrixXd basis;
  VectorXd w;
  std::vector<double> weight;
  std::vector<int> order;
  void reserve(int n, int nt);
};

/// Algorithm 2 with Algorithm 1 (modified Gram-Schmidt) for every task: for task i, the rows of
/// the tasks sorted by alpha(i, :) (descending, ties in task order, zero priorities dropped) are
/// orthogonalised in turn; a row joins the basis when its remainder's norm exceeds `eps`, with
/// the priority of its task as weight, and P_i = I - B^T A B. `row_start` has nt + 1 entries;
/// `out` must hold nt (n, n) matrices; `work` must be reserved for (n, nt).
void generalized_projectors(const MatrixXd& jacobian, const std::vector<int>& row_start,
                            const Eigen::Ref<const RowMatrixXd>& alpha, double eps, std::vector<MatrixXd>& out,
                            ProjectorWork& work);

}  // namespace ghc_engine
