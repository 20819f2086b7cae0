// The task laws of the compiled engine: one typed description per built-in task.
//
// A law holds what stays fixed for a task (its frame, gains, geometry), by name; each Python task
// builds its law with one method (`Task.compiled_law`). What changes every tick (targets,
// measurements, integrators) comes in the tick's parameter vector as the law's named input fields
// (`inputs`): the engine lays them out and reports the layout, and the Python side fills them by
// these names (the task's attributes), so no side knows the other's offsets.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <variant>
#include <vector>

namespace ghc_engine {

/// One per-tick input of a law: the Python task's attribute it is read from (dotted for a nested
/// task), its shape, and whether the tick writes it back (an integrator).
struct InputField {
  std::string name;
  int rows = 1;
  int cols = 1;
  bool written = false;
  int size() const { return rows * cols; }
};

/// The PI force law of eq. 3 (ForceTask.commanded_force).
struct ForceGains {
  double kp = 0.0, ki = 0.0, kd_velocity = 0.0, integral_limit = 0.0;
  bool wrench_in_dynamics = true;
};

struct FramePositionLaw {
  int frame = -1;
  std::vector<int> axes{0, 1, 2};
  double kp = 0.0, kd = 0.0;
  enum Input { kTarget, kTargetVelocity, kTargetAcceleration };
  static std::vector<InputField> inputs(int) {
    return {{"target", 3}, {"target_velocity", 3}, {"target_acceleration", 3}};
  }
  int rows(int) const { return static_cast<int>(axes.size()); }
};

struct FrameOrientationLaw {
  int frame = -1;
  double kp = 0.0, kd = 0.0;
  enum Input { kTarget, kTargetVelocity, kTargetAcceleration };
  static std::vector<InputField> inputs(int) {
    return {{"target", 3, 3}, {"target_velocity", 3}, {"target_acceleration", 3}};
  }
  int rows(int) const { return 3; }
};

struct PostureLaw {
  double kp = 0.0, kd = 0.0;
  enum Input { kTarget };
  static std::vector<InputField> inputs(int n) { return {{"target", n}}; }
  int rows(int n) const { return n; }
};

struct ForceLaw {
  int frame = -1;
  Eigen::Vector3d direction{0.0, 0.0, 1.0};
  ForceGains gains;
  enum Input { kTarget, kMeasured, kIntegral };
  static std::vector<InputField> inputs(int) {
    return {{"target", 1}, {"measured_force", 1}, {"integral", 1, 1, true}};
  }
  int rows(int) const { return 1; }
};

struct HybridForcePositionLaw {
  int frame = -1;
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  // rows: two tangents, the push direction
  double kp = 0.0, kd = 0.0;
  ForceGains gains;
  enum Input { kTarget, kForceTarget, kMeasured, kIntegral, kInContact };
  static std::vector<InputField> inputs(int) {
    return {{"target", 3}, {"force.target", 1}, {"force.measured_force", 1},
            {"force.integral", 1, 1, true}, {"in_contact", 1}};
  }
  int rows(int) const { return 3; }
};

struct DistanceLaw {
  int frame = -1;
  double safe_distance = 0.0, kp = 0.0, kd = 0.0;
  double min_distance = 1e-9;  // below it the direction is up (undefined at the centre)
  enum Input { kObstacle, kObstacleVelocity };
  static std::vector<InputField> inputs(int) { return {{"obstacle", 3}, {"obstacle_velocity", 3}}; }
  int rows(int) const { return 1; }
};

/// JointLimitTask: keep each joint `margin` inside its range (lower = q_min + margin, upper =
/// q_max - margin); a row per joint, active only inside the margin.
struct JointLimitLaw {
  Eigen::VectorXd lower, upper;
  double kp = 0.0, kd = 0.0;
  static std::vector<InputField> inputs(int) { return {}; }
  int rows(int n) const { return n; }
};

/// A task without a compiled law: its rows, computed in Python from `GHCTick::kinematics`.
struct ExternalLaw {
  int dim = 1;
  enum Input { kJacobian, kTarget, kError };
  std::vector<InputField> inputs(int n) const { return {{"jacobian", dim, n}, {"y", dim}, {"error", dim}}; }
  int rows(int) const { return dim; }
};

using TaskLaw = std::variant<FramePositionLaw, FrameOrientationLaw, PostureLaw, ForceLaw, HybridForcePositionLaw,
                             DistanceLaw, JointLimitLaw, ExternalLaw>;

/// The frame a law reads (-1: none).
inline int law_frame(const TaskLaw& law) {
  return std::visit(
      [](const auto& l) -> int {
        using L = std::decay_t<decltype(l)>;
        if constexpr (std::is_same_v<L, PostureLaw> || std::is_same_v<L, JointLimitLaw> ||
                      std::is_same_v<L, ExternalLaw>) {
          return -1;
        } else {
          return l.frame;
        }
      },
      law);
}

}  // namespace ghc_engine
