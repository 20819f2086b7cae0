#include "dual_active_set.hpp"

#include <Eigen/Jacobi>

#include <cmath>
#include <limits>
#include <stdexcept>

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

// Columns (j, j + 1) of `m` become (c x + s y, -s x + c y), vectorised (Eigen's plane rotation
// with c and -s applies exactly these products and sums).
template <class Block>
inline void rotate_columns(Block&& m, Eigen::Index j, double c, double s) {
  m.applyOnTheRight(j, j + 1, Eigen::JacobiRotation<double>(c, -s));
}
}  // namespace

void DualActiveSetSolver::reserve(Eigen::Index variables, Eigen::Index constraints) {
  if (variables > J_.rows()) {
    L_.resize(variables, variables);
    J_.resize(variables, variables);
    R_.resize(variables, variables);
    d_.resize(variables);
    z_.resize(variables);
    r_.resize(variables);
    u_.resize(variables + 1);
    p_tail_.resize(variables);
    active_.resize(variables);
  }
  if (constraints > s_.size()) {
    s_.resize(constraints);
    row_norm_.resize(constraints);
    is_active_.resize(constraints);
  }
}

// Constraint i reads n_i^T x >= b_i with n_i = -G_i^T, b_i = -h_i; its slack is h_i - G_i x.
// Every work array is a leading block of a member buffer (no allocation within the capacity).
QPStatus DualActiveSetSolver::solve(const ConstMatrixRef& P, const ConstVectorRef& c, const ConstMatrixRef& G,
                                    const ConstVectorRef& h, Eigen::Ref<Eigen::VectorXd> x,
                                    Eigen::Index diagonal_tail, Eigen::Index tail_bounds_row) {
  const Eigen::Index k = P.rows();
  const Eigen::Index m = G.rows();
  const Eigen::Index head = k - diagonal_tail;
  if (P.cols() != k || c.size() != k || x.size() != k || h.size() != m || (m > 0 && G.cols() != k) ||
      diagonal_tail < 0 || diagonal_tail > k) {
    throw std::invalid_argument("P (k, k), c (k,), x (k,), G (m, k), h (m,) and the tail must agree");
  }
  reserve(k, m);
  k_ = k;
  iterations_ = 0;
  q_ = 0;
  // P = blockdiag(P_head, diag(p_tail)): factor the head only, in place.
  auto L = L_.topLeftCorner(head, head);
  L = P.topLeftCorner(head, head);
  const Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(L);
  if (llt.info() != Eigen::Success) return QPStatus::kNotConvex;
  auto p_tail = p_tail_.head(diagonal_tail);
  p_tail = P.diagonal().tail(diagonal_tail);
  if (diagonal_tail > 0 && !(p_tail.minCoeff() > 0.0)) return QPStatus::kNotConvex;
  // The unconstrained minimiser.
  x.head(head) = -c.head(head);
  llt.solveInPlace(x.head(head));
  x.tail(diagonal_tail) = -c.tail(diagonal_tail).cwiseQuotient(p_tail);
  auto J = J_.topLeftCorner(k, k);
  auto R = R_.topLeftCorner(k, k);
  auto d = d_.head(k);
  auto z = z_.head(k);
  auto r = r_.head(k);
  auto u = u_.head(k + 1);
  auto s = s_.head(m);
  auto row_norm = row_norm_.head(m);
  auto is_active = is_active_.head(m);
  bool have_j = false;
  R.setZero();
  // The tail's bounds x_tail >= 0 (rows tail_bounds_row.. of G, each -e_j): where every
  // unconstrained x_tail is negative they are all active at the solution of the problem reduced
  // to them; start there. With J's columns ordered [tail, head], J^T n_j = e_j / sqrt(p_j), so
  // R = diag(p_tail)^-1/2 and the multipliers are c_tail: no rotation, no iteration.
  const bool start_on_bounds = tail_bounds_row >= 0 && diagonal_tail > 0 &&
                               x.tail(diagonal_tail).maxCoeff() < 0.0;
  u.setZero();
  is_active.setConstant(false);
  const int max_iterations = max_iterations_factor * static_cast<int>(m + k) + 10;
  // Row scales for the feasibility test: |h_i| and |G_i| |x| in the row's own units.
  row_norm = G.rowwise().lpNorm<Eigen::Infinity>();
  if (start_on_bounds) {
    J.setZero();
    for (Eigen::Index j = 0; j < diagonal_tail; ++j) {
      J(head + j, j) = 1.0 / std::sqrt(p_tail[j]);
      R(j, j) = J(head + j, j);
      u[j] = c[head + j];
      active_[j] = static_cast<int>(tail_bounds_row + j);
      is_active[tail_bounds_row + j] = true;
    }
    auto top = J.block(0, diagonal_tail, head, head);
    top.setIdentity();
    llt.matrixU().solveInPlace(top);
    x.tail(diagonal_tail).setZero();
    q_ = static_cast<int>(diagonal_tail);
    have_j = true;
  }
  while (true) {
    // The most violated constraint.
    s = h;
    s.noalias() -= G * x;
    const double x_scale = x.lpNorm<Eigen::Infinity>();
    Eigen::Index p = -1;
    double worst = 0.0;
    for (Eigen::Index i = 0; i < m; ++i) {
      if (is_active[i]) continue;
      const double scale = 1.0 + std::abs(h[i]) + row_norm[i] * x_scale;
      const double scaled = s[i] / scale;
      if (scaled < -1e-10 && scaled < worst) {
        worst = scaled;
        p = i;
      }
    }
    if (p < 0) return QPStatus::kOptimal;
    if (!have_j) {  // J = L^-T = blockdiag(U_head^-1, diag(p_tail)^-1/2), needed from here on
      J.setZero();
      auto top = J.topLeftCorner(head, head);
      top.setIdentity();
      llt.matrixU().solveInPlace(top);
      J.diagonal().tail(diagonal_tail) = p_tail.cwiseSqrt().cwiseInverse();
      have_j = true;
    }
    double u_plus = 0.0;  // multiplier of p
    // Step 2: move until p is satisfied, dropping blocking constraints.
    while (true) {
      if (++iterations_ > max_iterations) return QPStatus::kMaxIterations;
      d.noalias() = J.transpose() * G.row(p).transpose();
      d = -d;  // J^T n_p
      const Eigen::Index free = k - q_;
      z.noalias() = J.rightCols(free) * d.tail(free);
      if (q_ > 0) {
        r.head(q_) = R.topLeftCorner(q_, q_).triangularView<Eigen::Upper>().solve(d.head(q_));
      }
      // Partial step: the first active multiplier to reach zero.
      double t1 = kInf;
      Eigen::Index l = -1;
      for (int j = 0; j < q_; ++j) {
        if (r[j] > 0.0) {
          const double ratio = u[j] / r[j];
          if (ratio < t1) {
            t1 = ratio;
            l = j;
          }
        }
      }
      // Full step: p becomes satisfied with equality.
      const double d2 = d.tail(free).squaredNorm();
      const double violation = h[p] - G.row(p).dot(x);  // < 0 while p is violated
      double t2 = kInf;
      if (free > 0 && d2 > 1e-24 * d.squaredNorm()) t2 = -violation / d2;
      const double t = std::min(t1, t2);
      if (t == kInf) return QPStatus::kInfeasible;
      if (t2 == kInf) {  // no primal step: move in the dual space, drop the blocking constraint
        for (int j = 0; j < q_; ++j) u[j] -= t * r[j];
        u_plus += t;
        drop_constraint(l);
        continue;
      }
      x.noalias() += t * z;
      for (int j = 0; j < q_; ++j) u[j] -= t * r[j];
      u_plus += t;
      if (t2 <= t1) {  // full step: add p
        add_constraint(p);
        u[q_ - 1] = u_plus;
        break;
      }
      drop_constraint(l);
    }
  }
}

void DualActiveSetSolver::add_constraint(Eigen::Index p) {
  const Eigen::Index k = k_;
  // d = J^T n_p was computed for the current J; rotate its tail onto index q.
  for (Eigen::Index j = k - 1; j > q_; --j) {
    double c, s, r;
    givens(d_[j - 1], d_[j], c, s, r);
    if (s == 0.0) continue;
    d_[j - 1] = r;
    d_[j] = 0.0;
    rotate_columns(J_.topRows(k), j - 1, c, s);
  }
  R_.col(q_).head(q_ + 1) = d_.head(q_ + 1);
  active_[q_] = static_cast<int>(p);
  is_active_[p] = true;
  ++q_;
}

void DualActiveSetSolver::drop_constraint(Eigen::Index l) {
  const Eigen::Index k = k_;
  is_active_[active_[l]] = false;
  for (Eigen::Index j = l; j < q_ - 1; ++j) {
    active_[j] = active_[j + 1];
    u_[j] = u_[j + 1];
    R_.col(j).head(k) = R_.col(j + 1).head(k);
  }
  R_.col(q_ - 1).head(k).setZero();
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
    rotate_columns(J_.topRows(k), j, c, s);
  }
}

}  // namespace ghc_engine
