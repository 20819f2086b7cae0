// The interface of the tick's QP solvers: a dense strictly convex QP, solved once per tick.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

namespace ghc_engine {

enum class QPStatus : int { kOptimal = 0, kInfeasible = 1, kMaxIterations = 2, kNotConvex = 3 };

/// minimise 1/2 x^T P x + c^T x subject to G x <= h, for a symmetric positive definite P.
///
/// A solver is one subclass: `GHCTick` holds one and calls `reserve` once, at construction, with
/// the largest problem it will pass, then `solve` every tick.
class QPSolver {
 public:
  using ConstMatrixRef = Eigen::Ref<const Eigen::MatrixXd>;
  using ConstVectorRef = Eigen::Ref<const Eigen::VectorXd>;

  virtual ~QPSolver() = default;

  /// Sizes the work buffers for up to `variables` unknowns and `constraints` rows.
  virtual void reserve(Eigen::Index variables, Eigen::Index constraints) = 0;

  /// Solves the problem; `x` (k entries) receives the solution. `G` is (m, k), `h` (m,). The last
  /// `diagonal_tail` variables have a diagonal block of P, uncoupled from the others (the limit
  /// slacks). If `tail_bounds_row` >= 0, rows tail_bounds_row .. tail_bounds_row + diagonal_tail - 1
  /// of G are the bounds x_tail >= 0 (row j is -e_j). A solver may use both hints or ignore them.
  virtual QPStatus solve(const ConstMatrixRef& P, const ConstVectorRef& c, const ConstMatrixRef& G,
                         const ConstVectorRef& h, Eigen::Ref<Eigen::VectorXd> x, Eigen::Index diagonal_tail,
                         Eigen::Index tail_bounds_row) = 0;

  /// Iterations of the last solve (constraint additions and removals).
  virtual int iterations() const = 0;
  /// Number of constraints active at the last solution.
  virtual int n_active() const = 0;
};

/// The names `make_qp_solver` takes, the default first.
const std::vector<std::string>& qp_solver_names();

/// A new solver by name ("dual_active_set" or "daqp"); throws std::invalid_argument otherwise.
std::unique_ptr<QPSolver> make_qp_solver(const std::string& name);

}  // namespace ghc_engine
