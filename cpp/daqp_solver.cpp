#include "daqp_solver.hpp"

#include <cmath>
#include <stdexcept>

extern "C" {
#include "api.h"
#include "constants.h"
}

namespace ghc_engine {

void DaqpSolver::reserve(Eigen::Index variables, Eigen::Index constraints) {
  if (variables * variables > H_.size()) H_.resize(variables * variables);
  if (variables > f_.size()) f_.resize(variables);
  if (constraints * variables > A_.size()) A_.resize(constraints * variables);
  if (constraints > upper_.size()) {
    upper_.resize(constraints);
    lower_.setConstant(constraints, -DAQP_INF);
    lam_.resize(constraints);
    sense_.assign(static_cast<std::size_t>(constraints), 0);
  }
}

QPStatus DaqpSolver::solve(const ConstMatrixRef& P, const ConstVectorRef& c, const ConstMatrixRef& G,
                           const ConstVectorRef& h, Eigen::Ref<Eigen::VectorXd> x, Eigen::Index /*diagonal_tail*/,
                           Eigen::Index /*tail_bounds_row*/) {
  const Eigen::Index k = P.rows();
  const Eigen::Index m = G.rows();
  reserve(k, m);
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Eigen::Map<Eigen::MatrixXd>(H_.data(), k, k) = P;
  f_.head(k) = c;
  Eigen::Map<RowMajor>(A_.data(), m, k) = G;
  upper_.head(m) = h;
  for (Eigen::Index i = 0; i < m; ++i) sense_[static_cast<std::size_t>(i)] = 0;  // DAQP marks them

  DAQPProblem problem{};
  problem.n = static_cast<int>(k);
  problem.m = static_cast<int>(m);
  problem.ms = 0;  // every row general: the slacks' bounds are rows of G
  problem.H = H_.data();
  problem.f = f_.data();
  problem.A = m > 0 ? A_.data() : nullptr;
  problem.bupper = m > 0 ? upper_.data() : nullptr;
  problem.blower = m > 0 ? lower_.data() : nullptr;
  problem.sense = m > 0 ? sense_.data() : nullptr;
  problem.break_points = nullptr;
  problem.nh = 0;
  problem.problem_type = 0;
  DAQPSettings settings;
  daqp_default_settings(&settings);
  DAQPResult result{};
  result.x = x.data();
  result.lam = m > 0 ? lam_.data() : nullptr;
  daqp_quadprog(&result, &problem, &settings);
  exit_flag_ = result.exitflag;
  iterations_ = result.iter;
  n_active_ = 0;
  for (Eigen::Index i = 0; i < m; ++i) n_active_ += lam_[i] != 0.0;
  switch (result.exitflag) {
    case DAQP_EXIT_OPTIMAL:
    case DAQP_EXIT_OPTIMAL_INEXACT:
      return x.allFinite() ? QPStatus::kOptimal : QPStatus::kNotConvex;
    case DAQP_EXIT_INFEASIBLE:
      return QPStatus::kInfeasible;
    case DAQP_EXIT_ITERLIMIT:
    case DAQP_EXIT_CYCLE:
      return QPStatus::kMaxIterations;
    default:
      return QPStatus::kNotConvex;
  }
}

}  // namespace ghc_engine
