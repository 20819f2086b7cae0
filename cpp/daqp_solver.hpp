// The tick's QP through DAQP (Arnström, Bemporad and Axehill, "A dual active-set solver for
// embedded quadratic programming using recursive LDL^T updates", IEEE TAC 67(8), 2022), the
// maintained dual active-set library built from its pinned source release (CMakeLists.txt).
#pragma once

#include <Eigen/Dense>
#include <vector>

#include "qp_solver.hpp"

namespace ghc_engine {

/// minimise 1/2 x^T P x + c^T x subject to G x <= h through `daqp_quadprog`.
///
/// The problem is copied into contiguous buffers sized by `reserve` (DAQP reads a dense P and a
/// row-major G). DAQP sets up and frees its own workspace in every solve: unlike the own solver,
/// this one allocates on the heap each tick. The tick's hints (the slacks' diagonal block and
/// bound rows) are not used: the bound rows stay general rows.
class DaqpSolver final : public QPSolver {
 public:
  void reserve(Eigen::Index variables, Eigen::Index constraints) override;
  QPStatus solve(const ConstMatrixRef& P, const ConstVectorRef& c, const ConstMatrixRef& G,
                 const ConstVectorRef& h, Eigen::Ref<Eigen::VectorXd> x, Eigen::Index diagonal_tail = 0,
                 Eigen::Index tail_bounds_row = -1) override;
  int iterations() const override { return iterations_; }
  int n_active() const override { return n_active_; }
  /// DAQP's exit flag of the last solve (1 optimal; see DAQP's constants.h).
  int exit_flag() const { return exit_flag_; }

 private:
  Eigen::VectorXd H_, f_, A_, upper_, lower_, lam_;
  std::vector<int> sense_;
  int iterations_ = 0;
  int n_active_ = 0;
  int exit_flag_ = 0;
};

}  // namespace ghc_engine
