// A dense strictly convex QP solver: the dual active-set method of Goldfarb and Idnani
// ("A numerically stable dual method for solving strictly convex quadratic programs",
// Mathematical Programming 27, 1983), written for the small problems of one control tick.
#pragma once

#include <Eigen/Dense>

#include "qp_solver.hpp"

namespace ghc_engine {

/// minimise 1/2 x^T P x + c^T x subject to G x <= h, for a symmetric positive definite P.
///
/// The work buffers have a capacity (`reserve`): a problem within it is solved without a heap
/// allocation; a larger one grows them first.
class DualActiveSetSolver final : public QPSolver {
 public:
  /// Sizes the work buffers for up to `variables` unknowns and `constraints` rows.
  void reserve(Eigen::Index variables, Eigen::Index constraints) override;

  /// Solves the problem; `x` (k entries) receives the solution. `G` is (m, k), `h` (m,). The last
  /// `diagonal_tail` variables must have a diagonal block of P, uncoupled from the others (the
  /// limit slacks): only the leading block is factorised. If `tail_bounds_row` >= 0, rows
  /// tail_bounds_row .. tail_bounds_row + diagonal_tail - 1 of G are the bounds x_tail >= 0
  /// (row j is -e_j); the solver then starts with them active when that is the reduced optimum.
  QPStatus solve(const ConstMatrixRef& P, const ConstVectorRef& c, const ConstMatrixRef& G,
                 const ConstVectorRef& h, Eigen::Ref<Eigen::VectorXd> x, Eigen::Index diagonal_tail = 0,
                 Eigen::Index tail_bounds_row = -1) override;

  int iterations() const override { return iterations_; }
  int n_active() const override { return q_; }
  /// Largest number of iterations (constraint additions and drops) before giving up, per
  /// constraint and variable.
  int max_iterations_factor = 10;

 private:
  void add_constraint(Eigen::Index p);
  void drop_constraint(Eigen::Index l);

  Eigen::Index k_ = 0;  // unknowns of the problem being solved
  Eigen::MatrixXd L_;   // the leading block of P, factorised in place
  Eigen::MatrixXd J_;   // L^-T, then rotated: J^T N = [R; 0] for the active normals N
  Eigen::MatrixXd R_;   // upper triangular, first q_ columns used
  Eigen::VectorXd d_, z_, r_, u_, p_tail_, s_, row_norm_;
  Eigen::VectorXi active_;
  Eigen::Matrix<bool, Eigen::Dynamic, 1> is_active_;
  int q_ = 0;
  int iterations_ = 0;
};

}  // namespace ghc_engine
