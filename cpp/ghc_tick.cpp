#include "ghc_tick.hpp"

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

// The force task's PI law (ForceTask.commanded_force): advances the integral in place.
double commanded_force(const ForceGains& g, double target, double measured, double& integral, double dt) {
  const double err = target - measured;
  if (g.ki > 0.0) {
    const double bound = g.integral_limit / g.ki;
    integral = std::clamp(integral + err * dt, -bound, bound);
  }
  const double feedforward = g.wrench_in_dynamics ? 0.0 : target;
  return feedforward + g.kp * err + g.ki * integral;
}

template <class... Ts>
struct overloaded : Ts... {
  using Ts::operator()...;
};
template <class... Ts>
overloaded(Ts...) -> overloaded<Ts...>;
}  // namespace

GHCTick::GHCTick(const std::string& model_text, const std::vector<int>& frame_ids,
                 const std::vector<TaskLaw>& laws, bool has_limits, LimitSpec limits, Settings settings)
    : dynamics_(model_text, frame_ids),
      has_limits_(has_limits),
      limits_(std::move(limits)),
      settings_(settings) {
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
}

void GHCTick::task_terms(double* params) {
  const double dt = settings_.dt;
  const VectorXd& q = q_;
  const VectorXd& v = v_;
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  for (std::size_t i = 0; i < tasks_.size(); ++i) {
    TaskSpec& t = tasks_[i];
    const int row = row_start_[i];
    double* p = params + t.offset;
    const auto in = [&](int field) { return p + t.input_offsets[field]; };
    std::visit(
        overloaded{
            [&](const ExternalLaw& law) {
              // Computed in Python from kinematics() at this state: J, y = xdd^d - Jdot v, error.
              jacobian_.middleRows(row, law.dim) =
                  Eigen::Map<const RowMajor>(in(ExternalLaw::kJacobian), law.dim, n_);
              target_.segment(row, law.dim) = Eigen::Map<const VectorXd>(in(ExternalLaw::kTarget), law.dim);
              error_.segment(row, law.dim) = Eigen::Map<const VectorXd>(in(ExternalLaw::kError), law.dim);
            },
            [&](const FramePositionLaw& law) {
              const FrameKinematics& f = dynamics_.frames[law.frame];
              const double* target = in(FramePositionLaw::kTarget);
              const double* velocity = in(FramePositionLaw::kTargetVelocity);
              const double* acceleration = in(FramePositionLaw::kTargetAcceleration);
              for (int r = 0; r < t.dim; ++r) {
                const int a = law.axes[r];
                const double err = target[a] - f.position[a];
                jacobian_.row(row + r) = f.jacobian.row(a);
                error_[row + r] = err;
                const double acc = acceleration[a] + law.kp * err + law.kd * (velocity[a] - f.velocity[a]);
                target_[row + r] = acc - f.jdot_v[a];
              }
            },
            [&](const FrameOrientationLaw& law) {
              const FrameKinematics& f = dynamics_.frames[law.frame];
              const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> target(
                  in(FrameOrientationLaw::kTarget));
              const double* velocity = in(FrameOrientationLaw::kTargetVelocity);
              const double* acceleration = in(FrameOrientationLaw::kTargetAcceleration);
              const Eigen::Vector3d err = log3(target * f.rotation.transpose());
              jacobian_.middleRows(row, 3) = f.jacobian.bottomRows(3);
              error_.segment<3>(row) = err;
              for (int r = 0; r < 3; ++r) {
                const double acc = acceleration[r] + law.kp * err[r] + law.kd * (velocity[r] - f.velocity[3 + r]);
                target_[row + r] = acc - f.jdot_v[3 + r];
              }
            },
            [&](const PostureLaw& law) {
              const double* target = in(PostureLaw::kTarget);
              jacobian_.middleRows(row, n_).setIdentity();
              for (int j = 0; j < n_; ++j) {
                const double err = target[j] - q[j];
                error_[row + j] = err;
                target_[row + j] = law.kp * err - law.kd * v[j];
              }
            },
            [&](const ForceLaw& law) {
              const FrameKinematics& f = dynamics_.frames[law.frame];
              const Eigen::Vector3d& u = law.direction;
              double& integral = *in(ForceLaw::kIntegral);
              const double desired = *in(ForceLaw::kTarget), measured = *in(ForceLaw::kMeasured);
              jacobian_.row(row) = u.transpose() * f.jacobian.topRows(3);
              const double drift = u.dot(f.jdot_v.head<3>());
              const VectorXd jt = jacobian_.row(row).transpose();
              const double lam_inv = jt.dot(llt_mass_.solve(jt));  // J M^-1 J^T (eq. 3)
              const double xd = u.dot(f.velocity.head<3>());
              const double fc = commanded_force(law.gains, desired, measured, integral, dt);
              target_[row] = lam_inv * fc - law.gains.kd_velocity * xd - drift;
              error_[row] = desired - measured;
            },
            [&](const HybridForcePositionLaw& law) {
              const FrameKinematics& f = dynamics_.frames[law.frame];
              const Eigen::Matrix3d& axes = law.axes;
              const Eigen::Map<const Eigen::Vector3d> target(in(HybridForcePositionLaw::kTarget));
              double& integral = *in(HybridForcePositionLaw::kIntegral);
              jacobian_.middleRows(row, 3) = axes * f.jacobian.topRows(3);
              const Eigen::Vector3d drift = axes * f.jdot_v.head<3>();
              Eigen::Vector3d err = axes * (target - f.position);
              const Eigen::Vector3d vel = axes * f.velocity.head<3>();
              Eigen::Vector3d acc = law.kp * err - law.kd * vel;
              if (*in(HybridForcePositionLaw::kInContact) != 0.0) {
                const double desired = *in(HybridForcePositionLaw::kForceTarget);
                const double measured = *in(HybridForcePositionLaw::kMeasured);
                const VectorXd jt = jacobian_.row(row + 2).transpose();
                const double lam_inv = jt.dot(llt_mass_.solve(jt));
                const double fc = commanded_force(law.gains, desired, measured, integral, dt);
                acc[2] = lam_inv * fc - law.gains.kd_velocity * vel[2];
                err[2] = desired - measured;
              } else if (dt > 0.0) {
                integral = 0.0;  // no integral wind-up while flying
              }
              error_.segment<3>(row) = err;
              target_.segment<3>(row) = acc - drift;
            },
            [&](const JointLimitLaw& law) {
              // One row per joint, active inside the margin: e = max(lower - q, 0) - max(q - upper, 0).
              jacobian_.middleRows(row, n_).setZero();
              for (int j = 0; j < n_; ++j) {
                const double err = std::max(law.lower[j] - q[j], 0.0) - std::max(q[j] - law.upper[j], 0.0);
                error_[row + j] = err;
                const bool near = err != 0.0;
                jacobian_(row + j, j) = near ? 1.0 : 0.0;
                target_[row + j] = near ? law.kp * err - law.kd * v[j] : 0.0;
              }
            },
            [&](const DistanceLaw& law) {
              const FrameKinematics& f = dynamics_.frames[law.frame];
              const Eigen::Map<const Eigen::Vector3d> obstacle(in(DistanceLaw::kObstacle));
              const Eigen::Map<const Eigen::Vector3d> obstacle_velocity(in(DistanceLaw::kObstacleVelocity));
              const Eigen::Vector3d rel = f.position - obstacle;
              const double d = rel.norm();
              const Eigen::Vector3d u =
                  d > law.min_distance ? Eigen::Vector3d(rel / d) : Eigen::Vector3d(0.0, 0.0, 1.0);
              jacobian_.row(row) = u.transpose() * f.jacobian.topRows(3);
              const double drift = u.dot(f.jdot_v.head<3>());
              const double d_dot = u.dot(f.velocity.head<3>() - obstacle_velocity);
              const double gap = std::max(law.safe_distance - d, 0.0);
              target_[row] = law.kp * gap - law.kd * d_dot - drift;
              error_[row] = gap;
            },
        },
        t.law);
  }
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

void GHCTick::velocity_bounds(const VectorXd& q) {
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

void generalized_projectors(const MatrixXd& jacobian, const std::vector<int>& row_start,
                            const MatrixXd& alpha, double eps, std::vector<MatrixXd>& out) {
  const int nt = static_cast<int>(alpha.rows());
  const int n = static_cast<int>(jacobian.cols());
  std::vector<int> order(nt);
  MatrixXd basis(n, n);
  VectorXd w(n);
  std::vector<double> weight(n);
  out.resize(nt);
  for (int i = 0; i < nt; ++i) {
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](int a, int b) { return alpha(i, a) > alpha(i, b); });
    int r = 0;
    for (int j : order) {
      const double a = alpha(i, j);
      if (!(a > 0.0) || r >= n) break;
      for (int row = row_start[j]; row < row_start[j + 1] && r < n; ++row) {
        w = jacobian.row(row).transpose();
        for (int b = 0; b < r; ++b) w -= w.dot(basis.col(b)) * basis.col(b);
        const double norm = w.norm();
        if (norm > eps) {
          basis.col(r) = w / norm;
          weight[r] = a;
          ++r;
        }
      }
    }
    MatrixXd& P = out[i];
    P.setIdentity(n, n);
    for (int b = 0; b < r; ++b) P.noalias() -= weight[b] * basis.col(b) * basis.col(b).transpose();
  }
}

void GHCTick::projectors(const MatrixXd& alpha) {
  generalized_projectors(jacobian_, row_start_, alpha, settings_.eps, projector_);
}

TickStatus GHCTick::solve(const VectorXd& v, const VectorXd& contact) {
  const int nt = n_tasks();
  const double w_r = settings_.regularization;
  const double w_t = settings_.torque_regularization;
  const double dt = settings_.dt;
  const MatrixXd& M = dynamics_.mass_matrix;
  // Per task: D_i = J_i^T J_i + w_r I = L_i L_i^T, b_i = J_i^T y_i - w_r d v;
  // Y_i = L_i^-1 P_i and z_i = L_i^-1 b_i, so that W = sum_i P_i D_i^-1 P_i = sum_i Y_i^T Y_i and
  // qdd0 = sum_i P_i D_i^-1 b_i = sum_i Y_i^T z_i.
  W_.setZero(n_, n_);
  qdd0_.setZero(n_);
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
  MatrixXd& W = W_;
  W = W.selfadjointView<Eigen::Lower>();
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
    const double pivot = factor_.diagonal().minCoeff();
    factor_is_cholesky_ = pivot * pivot > kRankCut * w_scale;
  }
  if (!factor_is_cholesky_) {  // W singular: the reachable accelerations are qdd0 + range(W)
    eig_.compute(W);
    const VectorXd& lam = eig_.eigenvalues();
    const double cut = kRankCut * w_scale;
    int r = 0;
    for (int j = 0; j < n_; ++j) r += lam[j] > cut ? 1 : 0;
    rank_cut_ = cut;
    factor_.resize(n_, r);
    int col = 0;
    for (int j = 0; j < n_; ++j) {
      if (lam[j] > cut) factor_.col(col++) = eig_.eigenvectors().col(j) * std::sqrt(lam[j]);
    }
  }
  const int r = static_cast<int>(factor_.cols());
  const int ns = has_limits_ ? n_ : 0;
  const int k = r + ns;
  const MatrixXd ML = M * factor_;
  const VectorXd Mq0 = M * qdd0_;
  P_.setZero(k, k);
  P_.topLeftCorner(r, r).noalias() = (2.0 * w_t) * ML.transpose() * ML;
  P_.topLeftCorner(r, r).diagonal().array() += 2.0;
  c_.setZero(k);
  c_.head(r).noalias() = (2.0 * w_t) * ML.transpose() * Mq0;
  int rows = 0;
  if (has_limits_) {
    P_.bottomRightCorner(ns, ns).diagonal().setConstant(2.0);
    // The exact penalty must outweigh the cost's pull on the velocity rows, which grows with the
    // largest acceleration in play: the tasks' (at most max_task_acceleration per row) or the
    // return from past a bound (the excess over dt). Same rule as Controller._slack_weight.
    double excess = 0.0;
    for (int j = 0; j < n_; ++j) {
      if (std::isfinite(upper_[j])) excess = std::max(excess, v[j] - upper_[j]);
      if (std::isfinite(lower_[j])) excess = std::max(excess, lower_[j] - v[j]);
    }
    const double scale = std::max(1.0, settings_.penalty_growth * excess / dt / settings_.max_task_acceleration);
    c_.tail(ns).setConstant(settings_.slack_weight * scale);
    int finite = 0;
    for (int j = 0; j < n_; ++j) finite += (std::isfinite(upper_[j]) ? 1 : 0) + (std::isfinite(lower_[j]) ? 1 : 0);
    rows = (limits_.torque ? 2 * n_ : 0) + finite + ns;
  }
  G_.setZero(rows, k);
  h_.setZero(rows);
  if (has_limits_) {
    int row = 0;
    if (limits_.torque) {
      const VectorXd bias = dynamics_.bias - contact + Mq0;
      G_.block(row, 0, n_, r) = ML;
      G_.block(row + n_, 0, n_, r) = -ML;
      h_.segment(row, n_) = limits_.tau_max - bias;
      h_.segment(row + n_, n_) = limits_.tau_max + bias;
      row += 2 * n_;
    }
    const VectorXd v_next = v + dt * qdd0_;  // at xi = 0
    for (int j = 0; j < n_; ++j) {  // velocity rows in [rad/s]
      if (std::isfinite(upper_[j])) {
        G_.block(row, 0, 1, r) = dt * factor_.row(j);
        G_(row, r + j) = -dt;
        h_[row++] = upper_[j] - v_next[j];
      }
    }
    for (int j = 0; j < n_; ++j) {
      if (std::isfinite(lower_[j])) {
        G_.block(row, 0, 1, r) = -dt * factor_.row(j);
        G_(row, r + j) = -dt;
        h_[row++] = v_next[j] - lower_[j];
      }
    }
    for (int j = 0; j < ns; ++j) G_(row++, r + j) = -1.0;  // s >= 0
  }
  const auto t_qp = std::chrono::steady_clock::now();
  const QPStatus status = qp_.solve(P_, c_, G_, h_, x_, ns, has_limits_ ? rows - ns : -1);
  qp_time_ = seconds_since(t_qp);
  if (status != QPStatus::kOptimal) {
    switch (status) {
      case QPStatus::kInfeasible: return TickStatus::kQPInfeasible;
      case QPStatus::kMaxIterations: return TickStatus::kQPMaxIterations;
      default: return TickStatus::kQPNotConvex;
    }
  }
  xi_ = x_.head(r);
  qdd_ = qdd0_ + factor_ * xi_;
  return TickStatus::kOptimal;
}

void GHCTick::kinematics(const VectorXd& q, const VectorXd& v, double* out) {
  const auto t0 = std::chrono::steady_clock::now();
  q_ = q;
  v_ = v;
  dynamics_.compute(q, v);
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

TickStatus GHCTick::compute(const VectorXd& q, const VectorXd& v, const MatrixXd& alpha, double* params,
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
    dynamics_.compute(q, v);
    llt_mass_.compute(dynamics_.mass_matrix);
    t_dynamics = seconds_since(t0);
  }
  kinematics_ready_ = false;
  const auto t1 = clock::now();
  task_terms(params);
  saturate_targets();
  velocity_bounds(q);
  const double t_tasks = seconds_since(t1);
  const auto t2 = clock::now();
  projectors(alpha);
  const double t_projectors = seconds_since(t2);
  const auto t3 = clock::now();
  const VectorXd contact =
      contact_torque ? VectorXd(Eigen::Map<const VectorXd>(contact_torque, n_)) : VectorXd::Zero(n_);
  const TickStatus status = solve(v, contact);
  const double t_solve = seconds_since(t3);
  double* times = out + layout_.times;
  times[0] = t_dynamics;
  times[1] = t_tasks;
  times[2] = t_projectors;
  times[3] = t_solve - qp_time_;  // the elimination and the QP's assembly
  times[4] = qp_time_;
  double* stats = out + layout_.stats;
  stats[0] = qp_.iterations();
  stats[1] = 0.0;
  stats[2] = static_cast<double>(factor_.cols());
  if (status != TickStatus::kOptimal) return status;
  const MatrixXd& M = dynamics_.mass_matrix;
  VectorXd tau = M * qdd_ + dynamics_.bias - contact;
  if (!tau.allFinite() || !qdd_.allFinite()) return TickStatus::kNonFinite;
  if (has_limits_ && limits_.torque) {
    const double excess = (tau.cwiseAbs() - limits_.tau_max).maxCoeff();
    const double accepted = settings_.torque_tol + settings_.torque_rel_tol * limits_.tau_max.maxCoeff();
    if (excess > accepted) return TickStatus::kTorqueExcess;
    if (excess > 0.0) {  // clip the solver's excess and keep the equation of motion exact
      const VectorXd clipped = tau.cwiseMin(limits_.tau_max).cwiseMax(-limits_.tau_max);
      qdd_ += llt_mass_.solve(clipped - tau);
      tau = clipped;
    }
  }
  // The per-task accelerations: u_i = D_i^-1 (b_i + P_i mu) with W mu = L xi.
  VectorXd mu;
  if (factor_is_cholesky_) {
    mu = factor_.transpose().triangularView<Eigen::Upper>().solve(xi_);
  } else {
    mu = VectorXd::Zero(n_);
    int col = 0;
    const VectorXd& lam = eig_.eigenvalues();
    for (int j = 0; j < n_; ++j) {
      if (lam[j] > rank_cut_) mu += eig_.eigenvectors().col(j) * (xi_[col++] / std::sqrt(lam[j]));
    }
  }
  Eigen::Map<VectorXd>(out + layout_.tau, n_) = tau;
  Eigen::Map<VectorXd>(out + layout_.qdd, n_) = qdd_;
  for (int i = 0; i < nt; ++i) {
    VectorXd ui = z_task_[i];  // u_i = D_i^-1 (b_i + P_i mu) = L_i^-T (z_i + Y_i mu)
    ui.noalias() += y_task_[i] * mu;
    task_llt_[i].matrixU().solveInPlace(ui);
    Eigen::Map<VectorXd>(out + layout_.qdd_task + i * n_, n_) = ui;
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        out + layout_.projectors + i * n_ * n_, n_, n_) = projector_[i];
    const int row = row_start_[i], dim = tasks_[i].dim;
    out[layout_.task_errors + i] = error_.segment(row, dim).norm();
    out[layout_.acceleration_errors + i] =
        (jacobian_.middleRows(row, dim) * qdd_ - target_.segment(row, dim)).norm();
  }
  const int r = static_cast<int>(factor_.cols());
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
    const VectorXd v_next = v + settings_.dt * qdd_;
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
