#include "ghc_tick.hpp"

#include "dual_active_set.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace ghc_engine {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

GHCTick::GHCTick(const std::string& model_text, const std::vector<int>& frame_ids,
                 const std::vector<TaskLaw>& laws, bool has_limits, LimitSpec limits, Settings settings,
                 std::unique_ptr<QPSolver> solver)
    : dynamics_(model_text, frame_ids),
      has_limits_(has_limits),
      limits_(std::move(limits)),
      settings_(settings),
      qp_(solver ? std::move(solver) : std::make_unique<DualActiveSetSolver>()) {
  n_ = dynamics_.nv();
  if (laws.empty()) throw std::invalid_argument("tasks must name at least one task");
  m_ = 0;
  int offset = 0;
  for (const TaskLaw& law : laws) {
    TaskSpec t;
    t.law = law;
    const int frame = law_frame(law);
    const bool frameless = std::holds_alternative<PostureLaw>(law) || std::holds_alternative<JointLimitLaw>(law) ||
                           std::holds_alternative<ExternalLaw>(law);
    if (!frameless && (frame < 0 || frame >= dynamics_.n_frames())) {
      throw std::invalid_argument("task frame index out of range");
    }
    std::visit(
        [&](const auto& l) {
          t.dim = l.rows(n_);
          t.inputs = l.inputs(n_);
        },
        law);
    if (const auto* p = std::get_if<FramePositionLaw>(&law)) {
      for (int a : p->axes) {
        if (a < 0 || a > 2) throw std::invalid_argument("frame position axes must be among 0, 1, 2");
      }
    }
    if (const auto* p = std::get_if<JointLimitLaw>(&law)) {
      if (p->lower.size() != n_ || p->upper.size() != n_) {
        throw std::invalid_argument("joint-limit bounds must have one entry per joint");
      }
    }
    if (t.dim < 1) throw std::invalid_argument("every task needs at least one row");
    t.offset = offset;
    int at = 0;
    for (const InputField& f : t.inputs) {
      t.input_offsets.push_back(at);
      at += f.size();
    }
    offset += at;
    row_start_.push_back(m_);
    m_ += t.dim;
    tasks_.push_back(std::move(t));
  }
  n_params_ = offset;
  row_start_.push_back(m_);
  if (has_limits_) {
    const auto ok = [&](const VectorXd& x) { return x.size() == n_; };
    if (!ok(limits_.q_min) || !ok(limits_.q_max) || !ok(limits_.v_max) || !ok(limits_.tau_max) ||
        !ok(limits_.braking_acceleration)) {
      throw std::invalid_argument("limits must have one entry per joint");
    }
  }
  const int nt = n_tasks();
  int at = 0;
  const auto take = [&](int size) {
    const int start = at;
    at += size;
    return start;
  };
  layout_.tau = take(n_);
  layout_.qdd = take(n_);
  layout_.qdd_task = take(nt * n_);
  layout_.slack = take(n_);
  layout_.task_errors = take(nt);
  layout_.acceleration_errors = take(nt);
  layout_.projectors = take(nt * n_ * n_);
  layout_.times = take(5);
  layout_.stats = take(3);
  layout_.active = take(6 * n_);
  layout_.size = at;
  jacobian_ = MatrixXd::Zero(m_, n_);
  target_ = VectorXd::Zero(m_);
  error_ = VectorXd::Zero(m_);
  projector_.assign(nt, MatrixXd::Identity(n_, n_));
  task_llt_.resize(nt);
  y_task_.assign(nt, MatrixXd::Zero(n_, n_));
  z_task_.assign(nt, VectorXd::Zero(n_));
  upper_is_position_.setConstant(n_, false);
  lower_is_position_.setConstant(n_, false);
  // Every per-tick buffer at its largest size, so that a tick allocates nothing.
  q_ = VectorXd::Zero(n_);
  v_ = VectorXd::Zero(n_);
  contact_ = VectorXd::Zero(n_);
  upper_ = VectorXd::Zero(n_);
  lower_ = VectorXd::Zero(n_);
  llt_mass_ = Eigen::LLT<MatrixXd>(n_);
  for (auto& llt : task_llt_) llt = Eigen::LLT<MatrixXd>(n_);
  projector_work_.reserve(n_, nt);
  W_ = MatrixXd::Zero(n_, n_);
  D_ = MatrixXd::Zero(n_, n_);
  factor_ = MatrixXd::Zero(n_, n_);
  ML_ = MatrixXd::Zero(n_, n_);
  for (VectorXd* x : {&Mq0_, &bias_, &v_next_, &tau_, &clipped_, &mu_, &ui_, &column_, &solved_, &qdd0_, &qdd_}) {
    *x = VectorXd::Zero(n_);
  }
  row_error_ = VectorXd::Zero(m_);
  llt_ = Eigen::LLT<MatrixXd>(n_);
  eig_.reserve(n_);
  // The QP over [xi; s]: at most n + n unknowns and 2n torque rows, 2n velocity rows, n bounds.
  const int k_max = 2 * n_;
  const int rows_max = 5 * n_;
  P_ = MatrixXd::Zero(k_max, k_max);
  c_ = VectorXd::Zero(k_max);
  x_ = VectorXd::Zero(k_max);
  G_ = MatrixXd::Zero(rows_max, k_max);
  h_ = VectorXd::Zero(rows_max);
  qp_->reserve(k_max, rows_max);
}

void GHCTick::saturate_targets() {
  // Each task's y_i = xdd_i^d - Jdot_i v scaled down to ||y_i|| <= a_max sqrt(m_i) (the same
  // rule as Controller._saturated in Python): the limit slacks' exact penalty then outweighs any
  // task term, so the limits hold whenever they can be met, however far the targets.
  for (std::size_t i = 0; i < tasks_.size(); ++i) {
    auto y = target_.segment(row_start_[i], tasks_[i].dim);
    const double bound = settings_.max_task_acceleration * std::sqrt(static_cast<double>(tasks_[i].dim));
    const double norm = y.norm();
    if (norm > bound) y *= bound / norm;
  }
}

void GHCTick::velocity_bounds() {
  const VectorXd& q = q_;
  upper_.setConstant(n_, kInf);
  lower_.setConstant(n_, -kInf);
  upper_is_position_.setConstant(n_, false);
  lower_is_position_.setConstant(n_, false);
  if (!has_limits_) return;
  const LimitSpec& L = limits_;
  for (int j = 0; j < n_; ++j) {
    const double upper_v = L.velocity ? L.v_max[j] : kInf;
    const double lower_v = L.velocity ? -L.v_max[j] : -kInf;
    double upper_p = kInf, lower_p = -kInf;
    if (L.position) {
      const double two_a = 2.0 * L.braking_acceleration[j];
      upper_p = std::sqrt(two_a * std::max(L.q_max[j] - q[j], 0.0));
      lower_p = -std::sqrt(two_a * std::max(q[j] - L.q_min[j], 0.0));
    }
    upper_[j] = std::min(upper_v, upper_p);
    lower_[j] = std::max(lower_v, lower_p);
    upper_is_position_[j] = upper_p < upper_v;
    lower_is_position_[j] = lower_p > lower_v;
  }
}

TickStatus GHCTick::solve() {
  qp_time_ = 0.0;  // a tick that ends before its QP reports none
  const int nt = n_tasks();
  const double w_r = settings_.regularization;
  const double w_t = settings_.torque_regularization;
  const double dt = settings_.dt;
  const VectorXd& v = v_;
  const MatrixXd& M = dynamics_.mass_matrix;
  // Per task: D_i = J_i^T J_i + w_r I = L_i L_i^T, b_i = J_i^T y_i - w_r d v;
  // Y_i = L_i^-1 P_i and z_i = L_i^-1 b_i, so that W = sum_i P_i D_i^-1 P_i = sum_i Y_i^T Y_i and
  // qdd0 = sum_i P_i D_i^-1 b_i = sum_i Y_i^T z_i.
  W_.setZero();
  qdd0_.setZero();
  for (int i = 0; i < nt; ++i) {
    const auto Ji = jacobian_.middleRows(row_start_[i], tasks_[i].dim);
    const auto yi = target_.segment(row_start_[i], tasks_[i].dim);
    D_.noalias() = Ji.transpose() * Ji;
    D_.diagonal().array() += w_r;
    task_llt_[i].compute(D_);
    const auto L = task_llt_[i].matrixL();
    y_task_[i] = projector_[i];
    L.solveInPlace(y_task_[i]);
    z_task_[i].noalias() = Ji.transpose() * yi;
    z_task_[i] -= (w_r * settings_.damping) * v;
    L.solveInPlace(z_task_[i]);
    W_.selfadjointView<Eigen::Lower>().rankUpdate(y_task_[i].transpose());
    qdd0_.noalias() += y_task_[i].transpose() * z_task_[i];
  }
  for (int col = 1; col < n_; ++col) {  // W's upper triangle from its lower one
    for (int row = 0; row < col; ++row) W_(row, col) = W_(col, row);
  }
  const MatrixXd& W = W_;
  // W = L L^T: qdd = qdd0 + L xi and the tasks' part of the cost is ||xi||^2.
  // A pivot (or eigenvalue) below kRankCut times nt / w_r, a bound on W's eigenvalues
  // (P_i <= I, D_i^-1 <= I / w_r), counts as zero: W's rounding in the directions every
  // projector removes is ~1e-16 of that bound, and a priority short of 1 by delta leaves an
  // eigenvalue of about delta^2 / (|J_i|^2 + w_r), so priorities within ~1e-6 of 1 act as 1.
  constexpr double kRankCut = 1e-14;
  const double w_scale = nt / w_r;
  llt_.compute(W);
  factor_is_cholesky_ = llt_.info() == Eigen::Success;
  if (factor_is_cholesky_) {
    factor_ = llt_.matrixL();
    factor_cols_ = n_;
    const double pivot = factor_.diagonal().minCoeff();
    factor_is_cholesky_ = pivot * pivot > kRankCut * w_scale;
  }
  if (!factor_is_cholesky_) {  // W singular: the reachable accelerations are qdd0 + range(W)
    if (!eig_.compute(W)) return TickStatus::kNonFinite;  // W holds a NaN or an infinity
    const VectorXd& lam = eig_.eigenvalues();
    const double cut = kRankCut * w_scale;
    rank_cut_ = cut;
    int col = 0;
    for (int j = 0; j < n_; ++j) {
      if (lam[j] > cut) factor_.col(col++) = eig_.eigenvectors().col(j) * std::sqrt(lam[j]);
    }
    factor_cols_ = col;
  }
  const int r = factor_cols_;
  const auto factor = factor_.leftCols(r);
  const int ns = has_limits_ ? n_ : 0;
  const int k = r + ns;
  auto ML = ML_.leftCols(r);
  ML.noalias() = M * factor;
  Mq0_.noalias() = M * qdd0_;
  int rows = 0;
  int finite = 0;
  if (has_limits_) {
    for (int j = 0; j < n_; ++j) finite += (std::isfinite(upper_[j]) ? 1 : 0) + (std::isfinite(lower_[j]) ? 1 : 0);
    rows = (limits_.torque ? 2 * n_ : 0) + finite + ns;
  }
  k_ = k;
  rows_ = rows;
  auto P = P_.topLeftCorner(k, k);
  auto c = c_.head(k);
  auto G = G_.topLeftCorner(rows, k);
  auto h = h_.head(rows);
  P.setZero();
  P.topLeftCorner(r, r).noalias() = (2.0 * w_t) * ML.transpose() * ML;
  P.topLeftCorner(r, r).diagonal().array() += 2.0;
  c.setZero();
  c.head(r).noalias() = (2.0 * w_t) * ML.transpose() * Mq0_;
  if (has_limits_) {
    P.bottomRightCorner(ns, ns).diagonal().setConstant(2.0);
    // The exact penalty must outweigh the cost's pull on the velocity rows, which grows with the
    // largest acceleration in play: the tasks' (at most max_task_acceleration per row) or the
    // return from past a bound (the excess over dt). Same rule as Controller._slack_weight.
    double excess = 0.0;
    for (int j = 0; j < n_; ++j) {
      if (std::isfinite(upper_[j])) excess = std::max(excess, v[j] - upper_[j]);
      if (std::isfinite(lower_[j])) excess = std::max(excess, lower_[j] - v[j]);
    }
    const double scale = std::max(1.0, settings_.penalty_growth * excess / dt / settings_.max_task_acceleration);
    c.tail(ns).setConstant(settings_.slack_weight * scale);
  }
  G.setZero();
  h.setZero();
  if (has_limits_) {
    int row = 0;
    if (limits_.torque) {
      bias_ = dynamics_.bias - contact_ + Mq0_;
      G.block(row, 0, n_, r) = ML;
      G.block(row + n_, 0, n_, r) = -ML;
      h.segment(row, n_) = limits_.tau_max - bias_;
      h.segment(row + n_, n_) = limits_.tau_max + bias_;
      row += 2 * n_;
    }
    v_next_ = v + dt * qdd0_;  // at xi = 0
    for (int j = 0; j < n_; ++j) {  // velocity rows in [rad/s]
      if (std::isfinite(upper_[j])) {
        G.block(row, 0, 1, r) = dt * factor.row(j);
        G(row, r + j) = -dt;
        h[row++] = upper_[j] - v_next_[j];
      }
    }
    for (int j = 0; j < n_; ++j) {
      if (std::isfinite(lower_[j])) {
        G.block(row, 0, 1, r) = -dt * factor.row(j);
        G(row, r + j) = -dt;
        h[row++] = v_next_[j] - lower_[j];
      }
    }
    for (int j = 0; j < ns; ++j) G(row++, r + j) = -1.0;  // s >= 0
  }
  const auto t_qp = std::chrono::steady_clock::now();
  const QPStatus status = qp_->solve(P, c, G, h, x_.head(k), ns, has_limits_ ? rows - ns : -1);
  qp_time_ = seconds_since(t_qp);
  if (status != QPStatus::kOptimal) {
    switch (status) {
      case QPStatus::kInfeasible: return TickStatus::kQPInfeasible;
      case QPStatus::kMaxIterations: return TickStatus::kQPMaxIterations;
      default: return TickStatus::kQPNotConvex;
    }
  }
  qdd_ = qdd0_;
  qdd_.noalias() += factor * x_.head(r);  // x = [xi; s]
  return TickStatus::kOptimal;
}

void GHCTick::kinematics(const Eigen::Ref<const VectorXd>& q, const Eigen::Ref<const VectorXd>& v, double* out) {
  const auto t0 = std::chrono::steady_clock::now();
  q_ = q;
  v_ = v;
  dynamics_.compute(q_, v_);
  llt_mass_.compute(dynamics_.mass_matrix);
  kinematics_ready_ = true;
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Eigen::Map<RowMajor> mass(out, n_, n_);
  mass = dynamics_.mass_matrix;
  double* at = out + n_ * n_;
  Eigen::Map<VectorXd> bias(at, n_);
  bias = dynamics_.bias;
  at += n_;
  for (const FrameKinematics& f : dynamics_.frames) {
    Eigen::Map<Eigen::Vector3d> position(at);
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> rotation(at + 3);
    Eigen::Map<RowMajor> jacobian(at + 12, 6, n_);
    Eigen::Map<Vector6d> jdot_v(at + 12 + 6 * n_), velocity(at + 18 + 6 * n_);
    position = f.position;
    rotation = f.rotation;
    jacobian = f.jacobian;
    jdot_v = f.jdot_v;
    velocity = f.velocity;
    at += 24 + 6 * n_;
  }
  kinematics_time_ = seconds_since(t0);
}

TickStatus GHCTick::compute(const Eigen::Ref<const VectorXd>& q, const Eigen::Ref<const VectorXd>& v,
                            const Eigen::Ref<const RowMatrixXd>& alpha, double* params,
                            const double* contact_torque, double* out) {
  using clock = std::chrono::steady_clock;
  const int nt = n_tasks();
  const auto t0 = clock::now();
  double t_dynamics = 0.0;
  if (kinematics_ready_ && q == q_ && v == v_) {
    t_dynamics = kinematics_time_;  // computed by kinematics() for the Python tasks
  } else {
    q_ = q;
    v_ = v;
    dynamics_.compute(q_, v_);
    llt_mass_.compute(dynamics_.mass_matrix);
    t_dynamics = seconds_since(t0);
  }
  kinematics_ready_ = false;
  const auto t1 = clock::now();
  task_terms(params);
  saturate_targets();
  velocity_bounds();
  const double t_tasks = seconds_since(t1);
  const auto t2 = clock::now();
  generalized_projectors(jacobian_, row_start_, alpha, settings_.eps, projector_, projector_work_);
  const double t_projectors = seconds_since(t2);
  const auto t3 = clock::now();
  if (contact_torque) {
    contact_ = Eigen::Map<const VectorXd>(contact_torque, n_);
  } else {
    contact_.setZero();
  }
  const TickStatus status = solve();
  const double t_solve = seconds_since(t3);
  double* times = out + layout_.times;
  times[0] = t_dynamics;
  times[1] = t_tasks;
  times[2] = t_projectors;
  times[3] = t_solve - qp_time_;  // the elimination and the QP's assembly
  times[4] = qp_time_;
  double* stats = out + layout_.stats;
  stats[0] = qp_->iterations();
  stats[1] = 0.0;
  stats[2] = static_cast<double>(factor_cols_);
  if (status != TickStatus::kOptimal) return status;
  const MatrixXd& M = dynamics_.mass_matrix;
  VectorXd& tau = tau_;
  tau.noalias() = M * qdd_;
  tau += dynamics_.bias;
  tau -= contact_;
  if (!tau.allFinite() || !qdd_.allFinite()) return TickStatus::kNonFinite;
  if (has_limits_ && limits_.torque) {
    const double excess = (tau.cwiseAbs() - limits_.tau_max).maxCoeff();
    const double accepted = settings_.torque_tol + settings_.torque_rel_tol * limits_.tau_max.maxCoeff();
    if (excess > accepted) return TickStatus::kTorqueExcess;
    if (excess > 0.0) {  // clip the solver's excess and keep the equation of motion exact
      clipped_ = tau.cwiseMin(limits_.tau_max).cwiseMax(-limits_.tau_max);
      solved_ = clipped_ - tau;
      llt_mass_.solveInPlace(solved_);
      qdd_ += solved_;
      tau = clipped_;
    }
  }
  // The per-task accelerations: u_i = D_i^-1 (b_i + P_i mu) with W mu = L xi.
  VectorXd& mu = mu_;
  if (factor_is_cholesky_) {
    mu = x_.head(n_);  // xi (r = n)
    factor_.transpose().triangularView<Eigen::Upper>().solveInPlace(mu);
  } else {
    mu.setZero();
    int col = 0;
    const VectorXd& lam = eig_.eigenvalues();
    for (int j = 0; j < n_; ++j) {
      if (lam[j] > rank_cut_) mu += eig_.eigenvectors().col(j) * (x_[col++] / std::sqrt(lam[j]));
    }
  }
  Eigen::Map<VectorXd>(out + layout_.tau, n_) = tau;
  Eigen::Map<VectorXd>(out + layout_.qdd, n_) = qdd_;
  for (int i = 0; i < nt; ++i) {
    VectorXd& ui = ui_;  // u_i = D_i^-1 (b_i + P_i mu) = L_i^-T (z_i + Y_i mu)
    ui = z_task_[i];
    ui.noalias() += y_task_[i] * mu;
    task_llt_[i].matrixU().solveInPlace(ui);
    Eigen::Map<VectorXd>(out + layout_.qdd_task + i * n_, n_) = ui;
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        out + layout_.projectors + i * n_ * n_, n_, n_) = projector_[i];
    const int row = row_start_[i], dim = tasks_[i].dim;
    out[layout_.task_errors + i] = error_.segment(row, dim).norm();
    auto row_error = row_error_.head(dim);
    row_error.noalias() = jacobian_.middleRows(row, dim) * qdd_;
    row_error -= target_.segment(row, dim);
    out[layout_.acceleration_errors + i] = row_error.norm();
  }
  const int r = factor_cols_;
  for (int j = 0; j < n_; ++j) {
    out[layout_.slack + j] = has_limits_ ? std::max(x_[r + j] * settings_.dt, 0.0) : 0.0;
  }
  // Active bounds, in the order of Controller._active_limits: codes kind * n + joint with kinds
  // 0 tau_max, 1 tau_min, 2 v_max, 3 q_max, 4 v_min, 5 q_min.
  int count = 0;
  double* active = out + layout_.active;
  if (has_limits_) {
    if (limits_.torque) {
      for (int j = 0; j < n_; ++j) {
        const double tol = settings_.active_tol * std::max(1.0, limits_.tau_max[j]);
        if (tau[j] >= limits_.tau_max[j] - tol) active[count++] = j;
      }
      for (int j = 0; j < n_; ++j) {
        const double tol = settings_.active_tol * std::max(1.0, limits_.tau_max[j]);
        if (tau[j] <= tol - limits_.tau_max[j]) active[count++] = n_ + j;
      }
    }
    v_next_ = v_ + settings_.dt * qdd_;
    const VectorXd& v_next = v_next_;
    for (int j = 0; j < n_; ++j) {
      if (v_next[j] >= upper_[j] - settings_.active_tol) active[count++] = (upper_is_position_[j] ? 3 : 2) * n_ + j;
    }
    for (int j = 0; j < n_; ++j) {
      if (v_next[j] <= lower_[j] + settings_.active_tol) active[count++] = (lower_is_position_[j] ? 5 : 4) * n_ + j;
    }
  }
  stats[1] = count;
  return TickStatus::kOptimal;
}

}  // namespace ghc_engine
