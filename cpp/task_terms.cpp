// The task laws' rows of one tick: each law's Jacobian rows, desired accelerations and errors
// from the dynamics and kinematics computed at the tick's state (GHCTick::task_terms).
#include <algorithm>

#include "ghc_tick.hpp"

namespace ghc_engine {

namespace {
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
              jacobian_.row(row).noalias() = u.transpose() * f.jacobian.topRows(3);
              const double drift = u.dot(f.jdot_v.head<3>());
              const double lam_inv = inverse_mass_norm(row);  // J M^-1 J^T (eq. 3)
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
              jacobian_.middleRows(row, 3).noalias() = axes * f.jacobian.topRows(3);
              const Eigen::Vector3d drift = axes * f.jdot_v.head<3>();
              Eigen::Vector3d err = axes * (target - f.position);
              const Eigen::Vector3d vel = axes * f.velocity.head<3>();
              Eigen::Vector3d acc = law.kp * err - law.kd * vel;
              if (*in(HybridForcePositionLaw::kInContact) != 0.0) {
                const double desired = *in(HybridForcePositionLaw::kForceTarget);
                const double measured = *in(HybridForcePositionLaw::kMeasured);
                const double lam_inv = inverse_mass_norm(row + 2);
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
              jacobian_.row(row).noalias() = u.transpose() * f.jacobian.topRows(3);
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

double GHCTick::inverse_mass_norm(int row) {
  column_ = jacobian_.row(row).transpose();
  solved_ = column_;
  llt_mass_.solveInPlace(solved_);
  return column_.dot(solved_);
}


}  // namespace ghc_engine
