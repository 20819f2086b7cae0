// Algorithms 1 and 2 of the paper: the generalized projectors of every task.
#include "projectors.hpp"

namespace ghc_engine {

void ProjectorWork::reserve(int n, int nt) {
  basis.resize(n, n);
  w.resize(n);
  weight.resize(n);
  order.resize(nt);
}

void generalized_projectors(const MatrixXd& jacobian, const std::vector<int>& row_start,
                            const Eigen::Ref<const RowMatrixXd>& alpha, double eps, std::vector<MatrixXd>& out,
                            ProjectorWork& work) {
  const int nt = static_cast<int>(alpha.rows());
  const int n = static_cast<int>(jacobian.cols());
  std::vector<int>& order = work.order;
  MatrixXd& basis = work.basis;
  VectorXd& w = work.w;
  for (int i = 0; i < nt; ++i) {
    // The tasks by alpha(i, :), descending, ties in task order (a stable insertion sort: nt is
    // small, and it needs no buffer).
    for (int j = 0; j < nt; ++j) {
      int at = j;
      while (at > 0 && alpha(i, order[at - 1]) < alpha(i, j)) {
        order[at] = order[at - 1];
        --at;
      }
      order[at] = j;
    }
    int r = 0;
    for (int j : order) {
      const double a = alpha(i, j);
      if (!(a > 0.0) || r >= n) break;
      for (int row = row_start[j]; row < row_start[j + 1] && r < n; ++row) {
        w = jacobian.row(row).transpose();
        for (int b = 0; b < r; ++b) w -= w.dot(basis.col(b)) * basis.col(b);
        const double norm = w.norm();
        if (norm > eps) {
          basis.col(r) = w / norm;
          work.weight[r] = a;
          ++r;
        }
      }
    }
    MatrixXd& P = out[i];
    P.setIdentity();
    for (int b = 0; b < r; ++b) P.noalias() -= work.weight[b] * basis.col(b) * basis.col(b).transpose();
  }
}

}  // namespace ghc_engine
