#include "dual_active_set.hpp"

#include <cmath>
#include <limits>

namespace ghc_engine {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

// A Givens rotation (c, s) with c a + s b = hypot(a, b) and -s a + c b = 0.
inline void givens(double a, double b, double& c, double& s, double& r) {
  r = std::hypot(a, b);
  if (r == 0.0) {
    c = 1.0;
    s = 0.0;
  } else {
    c = a / r;
    s = b / r;
  }
}
}  // namespace

// Constraint i reads n_i^T x >= b_i with n_i = -G_i^T, b_i = -h_i; its slack is h_i - G_i x.
QPStatus DualActiveSetSolver::solve(const Eigen::MatrixXd& P, const Eigen::VectorXd& c,
                                    const Eigen::MatrixXd& G, const Eigen::VectorXd& h,
                                    Eigen::VectorXd& x, Eigen::Index diagonal_tail,
                                    Eigen::Index tail_bounds_row) {
  const Eigen::Index k = P.rows();
  const Eigen::Index m = G.rows();
  const Eigen::Index head = k - diagonal_tail;
  iterations_ = 0;
  q_ = 0;
  // P = blockdiag(P_head, diag(p_tail)): factor the head only.
  llt_.compute(P.topLeftCorner(head, head));
  if (llt_.info() != Eigen::Success) return QPStatus::kNotConvex;
  const Eigen::VectorXd p_tail = P.diagonal().tail(diagonal_tail);
  if (diagonal_tail > 0 && !(p_tail.minCoeff() > 0.0)) return QPStatus::kNotConvex;
  // The unconstrained minimiser.
  x.resize(k);
  x.head(head) = -llt_.solve(c.head(head));
  x.tail(diagonal_tail) = -c.tail(diagonal_tail).cwiseQuotient(p_tail);
  bool have_j = false;
  R_.setZero(k, k);
  // The tail's bounds x_tail >= 0 (rows tail_bounds_row.. of G, each -e_j): where every
  // unconstrained x_tail is negative they are all active at the solution of the problem reduced
  // to them; start there. With J's columns ordered [tail, head], J^T n_j = e_j / sqrt(p_j), so
  // R = diag(p_tail)^-1/2 and the multipliers are c_tail: no rotation, no iteration.
  const bool start_on_bounds = tail_bounds_row >= 0 && diagonal_tail > 0 &&
                               x.tail(diagonal_tail).maxCoeff() < 0.0;
  d_.resize(k);
  z_.resize(k);
  r_.resize(k);
  u_.setZero(k + 1);
  active_.resize(k);
  is_active_.setConstant(m, false);
  s_.resize(m);
  const int max_iterations = max_iterations_factor * static_cast<int>(m + k) + 10;
  // Row scales for the feasibility test: |h_i| and |G_i| |x| in the row's own units.
  row_norm_ = G.rowwise().lpNorm<Eigen::Infinity>();
  if (start_on_bounds) {
    J_.setZero(k, k);
    for (Eigen::Index j = 0; j < diagonal_tail; ++j) {
      J_(head + j, j) = 1.0 / std::sqrt(p_tail[j]);
      R_(j, j) = J_(head + j, j);
      u_[j] = c[head + j];
      active_[j] = static_cast<int>(tail_bounds_row + j);
      is_active_[tail_bounds_row + j] = true;
    }
    auto top = J_.block(0, diagonal_tail, head, head);
    top.setIdentity();
    llt_.matrixU().solveInPlace(top);
    x.tail(diagonal_tail).setZero();
    q_ = static_cast<int>(diagonal_tail);
    have_j = true;
  }
  while (true) {
    // The most violated constraint.
    s_.noalias() = h - G * x;
    const double x_scale = x.lpNorm<Eigen::Infinity>();
    Eigen::Index p = -1;
    double worst = 0.0;
    for (Eigen::Index i = 0; i < m; ++i) {
      if (is_active_[i]) continue;
      const double scale = 1.0 + std::abs(h[i]) + row_norm_[i] * x_scale;
      const double scaled = s_[i] / scale;
      if (scaled < -1e-10 && scaled < worst) {
        worst = scaled;
        p = i;
      }
    }
    if (p < 0) return QPStatus::kOptimal;
    if (!have_j) {  // J = L^-T = blockdiag(U_head^-1, diag(p_tail)^-1/2), needed from here on
      J_.setZero(k, k);
      auto top = J_.topLeftCorner(head, head);
      top.setIdentity();
      llt_.matrixU().solveInPlace(top);
      J_.diagonal().tail(diagonal_tail) = p_tail.cwiseSqrt().cwiseInverse();
      have_j = true;
    }
    double u_plus = 0.0;  // multiplier of p
    // Step 2: move until p is satisfied, dropping blocking constraints.
    while (true) {
      if (++iterations_ > max_iterations) return QPStatus::kMaxIterations;
      d_.noalias() = -(J_.transpose() * G.row(p).transpose());  // J^T n_p
      const Eigen::Index free = k - q_;
      z_.noalias() = J_.rightCols(free) * d_.tail(free);
      if (q_ > 0) {
        r_.head(q_) = R_.topLeftCorner(q_, q_).triangularView<Eigen::Upper>().solve(d_.head(q_));
      }
      // Partial step: the first active multiplier to reach zero.
      double t1 = kInf;
      Eigen::Index l = -1;
      for (int j = 0; j < q_; ++j) {
        if (r_[j] > 0.0) {
          const double ratio = u_[j] / r_[j];
          if (ratio < t1) {
            t1 = ratio;
            l = j;
          }
        }
      }
      // Full step: p becomes satisfied with equality.
      const double d2 = d_.tail(free).squaredNorm();
      const double violation = h[p] - G.row(p).dot(x);  // < 0 while p is violated
      double t2 = kInf;
      if (free > 0 && d2 > 1e-24 * d_.squaredNorm()) t2 = -violation / d2;
      const double t = std::min(t1, t2);
      if (t == kInf) return QPStatus::kInfeasible;
      if (t2 == kInf) {  // no primal step: move in the dual space, drop the blocking constraint
        for (int j = 0; j < q_; ++j) u_[j] -= t * r_[j];
        u_plus += t;
        drop_constraint(l);
        continue;
      }
      x.noalias() += t * z_;
      for (int j = 0; j < q_; ++j) u_[j] -= t * r_[j];
      u_plus += t;
      if (t2 <= t1) {  // full step: add p
        add_constraint(p);
        u_[q_ - 1] = u_plus;
        break;
      }
      drop_constraint(l);
    }
  }
}

void DualActiveSetSolver::add_constraint(Eigen::Index p) {
  const Eigen::Index k = J_.rows();
  // d = J^T n_p was computed for the current J; rotate its tail onto index q.
  for (Eigen::Index j = k - 1; j > q_; --j) {
    double c, s, r;
    givens(d_[j - 1], d_[j], c, s, r);
    if (s == 0.0) continue;
    d_[j - 1] = r;
    d_[j] = 0.0;
    for (Eigen::Index i = 0; i < k; ++i) {
      const double a = J_(i, j - 1);
      const double b = J_(i, j);
      J_(i, j - 1) = c * a + s * b;
      J_(i, j) = -s * a + c * b;
    }
  }
  R_.col(q_).head(q_ + 1) = d_.head(q_ + 1);
  active_[q_] = static_cast<int>(p);
  is_active_[p] = true;
  ++q_;
}

void DualActiveSetSolver::drop_constraint(Eigen::Index l) {
  const Eigen::Index k = J_.rows();
  is_active_[active_[l]] = false;
  for (Eigen::Index j = l; j < q_ - 1; ++j) {
    active_[j] = active_[j + 1];
    u_[j] = u_[j + 1];
    R_.col(j) = R_.col(j + 1);
  }
  R_.col(q_ - 1).setZero();
  --q_;
  // R is upper Hessenberg from column l: restore it with rotations of rows j, j + 1.
  for (Eigen::Index j = l; j < q_; ++j) {
    double c, s, r;
    givens(R_(j, j), R_(j + 1, j), c, s, r);
    if (s == 0.0) continue;
    R_(j, j) = r;
    R_(j + 1, j) = 0.0;
    for (Eigen::Index col = j + 1; col < q_; ++col) {
      const double a = R_(j, col);
      const double b = R_(j + 1, col);
      R_(j, col) = c * a + s * b;
      R_(j + 1, col) = -s * a + c * b;
    }
    for (Eigen::Index i = 0; i < k; ++i) {
      const double a = J_(i, j);
      const double b = J_(i, j + 1);
      J_(i, j) = c * a + s * b;
      J_(i, j + 1) = -s * a + c * b;
    }
  }
}

}  // namespace ghc_engine
