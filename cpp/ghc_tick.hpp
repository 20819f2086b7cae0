// One GHC control tick (paper eq. 13 with Algorithms 1 and 2), from the state to the torques.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

#include "dynamics.hpp"
#include "projectors.hpp"
#include "qp_solver.hpp"
#include "symmetric_eigen.hpp"
#include "task_laws.hpp"

namespace ghc_engine {

using Eigen::MatrixXd;
using Eigen::VectorXd;

/// A task as the tick holds it: its law, its rows and where its inputs lie in the parameters.
struct TaskSpec {
  TaskLaw law;
  int dim = 0;
  int offset = 0;                   // first entry of its inputs in the tick's parameter vector
  std::vector<InputField> inputs;   // the law's inputs, in order
  std::vector<int> input_offsets;   // each input's first entry, from `offset`
};

struct LimitSpec {
  VectorXd q_min, q_max, v_max, tau_max, braking_acceleration;
  bool position = true, velocity = true, torque = true;
};

struct Settings {
  double dt = 0.001;
  double regularization = 0.01;
  double torque_regularization = 0.01;
  double damping = 1.0;
  double slack_weight = 1e4;
  double eps = 1e-6;
  double max_task_acceleration = 300.0;  // bound on each task's RMS desired acceleration
  // The rules shared with the reference engine (ghc_gym/controller/constants.py passes them).
  double active_tol = 1e-6;       // a bound is active within this of it
  double torque_tol = 1e-4;       // accepted excess over a torque bound [N m] ...
  double torque_rel_tol = 1e-6;   // ... plus this share of the largest bound
  double penalty_growth = 100.0;  // growth of the slack penalty with the velocity excess
};

/// Status of a tick; the numbers are shared with the Python side.
enum class TickStatus : int {
  kOptimal = 0,
  kQPInfeasible = 1,
  kQPMaxIterations = 2,
  kQPNotConvex = 3,
  kNonFinite = 4,
  kTorqueExcess = 5,
};

/// Where each result lies in the output vector (offsets, in doubles).
struct OutputLayout {
  int tau, qdd, qdd_task, slack, task_errors, acceleration_errors, projectors, times, stats, active,
      size;
};

class GHCTick {
 public:
  /// `solver` solves the tick's QP (null: the own `DualActiveSetSolver`); the tick reserves its
  /// buffers for the largest problem.
  GHCTick(const std::string& model_text, const std::vector<int>& frame_ids,
          const std::vector<TaskLaw>& laws, bool has_limits, LimitSpec limits, Settings settings,
          std::unique_ptr<QPSolver> solver = nullptr);

  /// Computes the tick. `params` holds the tasks' targets and is updated in place (the force
  /// integrators); `contact_torque` is J_c^T w or empty; `out` has `layout().size` entries. Every
  /// buffer is sized at construction: a tick allocates nothing on the heap.
  TickStatus compute(const Eigen::Ref<const VectorXd>& q, const Eigen::Ref<const VectorXd>& v,
                     const Eigen::Ref<const RowMatrixXd>& alpha, double* params, const double* contact_torque,
                     double* out);

  /// Computes the dynamics and the tracked frames' kinematics of (q, v) and writes them to `out`
  /// (`kinematics_size()` entries: M row-major, h, then per frame position, rotation row-major,
  /// jacobian row-major (6 x n), jdot_v, velocity). The next `compute` at the same (q, v) reuses
  /// them: the tasks without a compiled law are evaluated in between, from these values.
  void kinematics(const Eigen::Ref<const VectorXd>& q, const Eigen::Ref<const VectorXd>& v, double* out);
  int kinematics_size() const { return n_ * n_ + n_ + dynamics_.n_frames() * (3 + 9 + 6 * n_ + 12); }

  const OutputLayout& layout() const { return layout_; }
  /// The tasks' laws as held, with their input layout in the parameter vector.
  const std::vector<TaskSpec>& tasks() const { return tasks_; }
  int n_params() const { return n_params_; }
  int nv() const { return n_; }
  int n_tasks() const { return static_cast<int>(tasks_.size()); }
  int solver_iterations() const { return qp_->iterations(); }
  /// The last QP solved, over [xi; s]: minimise 1/2 x^T P x + c^T x subject to G x <= h.
  MatrixXd qp_cost() const { return P_.topLeftCorner(k_, k_); }
  VectorXd qp_linear() const { return c_.head(k_); }
  MatrixXd qp_constraints() const { return G_.topLeftCorner(rows_, k_); }
  VectorXd qp_bounds() const { return h_.head(rows_); }

 private:
  void task_terms(double* params);
  /// J_r M^-1 J_r^T for the stacked Jacobian's row r (the force laws' eq. 3).
  double inverse_mass_norm(int row);
  void saturate_targets();
  void velocity_bounds();
  TickStatus solve();

  Dynamics dynamics_;
  std::vector<TaskSpec> tasks_;
  bool has_limits_;
  LimitSpec limits_;
  Settings settings_;
  int n_ = 0;
  int m_ = 0;  // stacked task rows
  int n_params_ = 0;
  std::vector<int> row_start_;
  OutputLayout layout_{};

  // Per-tick work, sized at construction.
  VectorXd q_, v_;
  VectorXd contact_;  // J_c^T w, or zero
  Eigen::LLT<MatrixXd> llt_mass_;  // of M(q)
  MatrixXd jacobian_;  // (m, n) stacked
  VectorXd target_;    // (m,) xdd^d - Jdot v
  VectorXd error_;     // (m,)
  VectorXd upper_, lower_;
  Eigen::Matrix<bool, Eigen::Dynamic, 1> upper_is_position_, lower_is_position_;
  std::vector<MatrixXd> projector_;
  std::vector<Eigen::LLT<MatrixXd>> task_llt_;  // D_i = J_i^T J_i + w_r I = L_i L_i^T
  std::vector<MatrixXd> y_task_;                // L_i^-1 P_i
  std::vector<VectorXd> z_task_;                // L_i^-1 b_i
  ProjectorWork projector_work_;
  MatrixXd W_, D_;
  MatrixXd factor_;               // L, its first r = factor_cols_ columns used
  int factor_cols_ = 0;
  MatrixXd ML_;                   // M L, first r columns used
  VectorXd Mq0_, bias_, v_next_, tau_, clipped_, mu_, ui_, column_, solved_, row_error_;
  VectorXd qdd0_, qdd_;
  MatrixXd P_, G_;                // the QP, in their leading (k_, k_) and (rows_, k_) blocks
  VectorXd c_, h_, x_;
  int k_ = 0, rows_ = 0;
  Eigen::LLT<MatrixXd> llt_;
  SymmetricEigen eig_;
  bool factor_is_cholesky_ = true;
  double qp_time_ = 0.0;
  bool kinematics_ready_ = false;  // dynamics_ holds (q_, v_) from kinematics()
  double kinematics_time_ = 0.0;
  double rank_cut_ = 0.0;
  std::unique_ptr<QPSolver> qp_;
};

}  // namespace ghc_engine
