// The tick's QP solver against a maintained library on recorded problems (benchmarks/solvers.py).
#pragma once

#include <Eigen/Dense>
#include <string>

namespace ghc_engine {

using Eigen::MatrixXd;
using Eigen::VectorXd;

struct RecordedSolve {
  int status = -1;  // the solver's own code: 0 optimal for both
  VectorXd x;
  double seconds = 0.0;  // median over the repeats
  int n_active = 0;
  int iterations = 0;
};

/// minimise 1/2 x^T P x + c^T x subject to G x <= h with `solver` ("dual_active_set",
/// "daqp" or "eiquadprog"), `repeats` times from a cold start; `diagonal_tail` and `tail_bounds_row` as the
/// tick passes them to the own solver (eiquadprog takes the rows as they are).
RecordedSolve solve_recorded(const std::string& solver, const MatrixXd& P, const VectorXd& c, const MatrixXd& G,
                             const VectorXd& h, int diagonal_tail, int tail_bounds_row, int repeats);

}  // namespace ghc_engine
