// Recorded QPs of the tick solved again by a tick solver (the own one, DAQP) or by eiquadprog (the
// Goldfarb-Idnani solver of the stack-of-tasks, linked from its package), timed inside C++.
#include "solver_comparison.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <vector>

#include <eiquadprog/eiquadprog-fast.hpp>

#include "qp_solver.hpp"

namespace ghc_engine {

namespace {
double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
}  // namespace

RecordedSolve solve_recorded(const std::string& solver, const MatrixXd& P, const VectorXd& c, const MatrixXd& G,
                             const VectorXd& h, int diagonal_tail, int tail_bounds_row, int repeats) {
  if (repeats < 1) throw std::invalid_argument("repeats must be at least 1");
  const Eigen::Index k = P.rows(), m = G.rows();
  if (P.cols() != k || c.size() != k || (m > 0 && G.cols() != k) || h.size() != m) {
    throw std::invalid_argument("P (k, k), c (k,), G (m, k) and h (m,) must agree");
  }
  RecordedSolve out;
  out.x = VectorXd::Zero(k);
  std::vector<double> times(repeats);
  using clock = std::chrono::steady_clock;
  if (solver != "eiquadprog") {  // a tick solver, as the tick calls it (buffers reserved first)
    const std::unique_ptr<QPSolver> qp = make_qp_solver(solver);
    qp->reserve(k, m);
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = clock::now();
      const QPStatus status = qp->solve(P, c, G, h, out.x, diagonal_tail, tail_bounds_row);
      times[r] = std::chrono::duration<double>(clock::now() - t0).count();
      out.status = static_cast<int>(status);
    }
    out.n_active = qp->n_active();
    out.iterations = qp->iterations();
  } else if (solver == "eiquadprog") {
    // minimise 1/2 x^T P x + c^T x subject to -G x + h >= 0, no equalities.
    eiquadprog::solvers::EiquadprogFast qp;
    qp.reset(static_cast<size_t>(k), 0, static_cast<size_t>(m));
    const MatrixXd CE(0, k), CI = -G;
    const VectorXd ce0(0);
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = clock::now();
      const auto status = qp.solve_quadprog(P, c, CE, ce0, CI, h, out.x);
      times[r] = std::chrono::duration<double>(clock::now() - t0).count();
      out.status = static_cast<int>(status);
    }
    out.n_active = static_cast<int>(qp.getActiveSetSize());
    out.iterations = qp.getIteratios();
  }
  out.seconds = median(times);
  return out;
}

}  // namespace ghc_engine
