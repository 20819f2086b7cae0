// Rigid-body quantities of one tick on Pinocchio's C++ API (the only file that includes Pinocchio).
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

namespace ghc_engine {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using Matrix6Xd = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

/// Kinematics of one tracked frame, world-aligned axes (as the Python RobotModel).
struct FrameKinematics {
  Eigen::Vector3d position;
  Eigen::Matrix3d rotation;
  Matrix6Xd jacobian;  // rows 0-2 linear, 3-5 angular, LOCAL_WORLD_ALIGNED
  Vector6d jdot_v;     // classical acceleration at zero joint acceleration
  Vector6d velocity;   // jacobian * v
};

/// M(q), h(q, v) and the tracked frames' kinematics of a fixed-base robot.
class Dynamics {
 public:
  /// `model_text`: a Pinocchio model serialised by `Model.saveToString()`; `frame_ids`: the
  /// Pinocchio frame indices tracked, in the order the tasks refer to them.
  Dynamics(const std::string& model_text, const std::vector<int>& frame_ids);
  ~Dynamics();
  Dynamics(const Dynamics&) = delete;
  Dynamics& operator=(const Dynamics&) = delete;

  /// The same algorithms, in the same order, as `RobotModel.compute`.
  void compute(const VectorXd& q, const VectorXd& v);

  int nv() const { return nv_; }
  int n_frames() const { return static_cast<int>(frames.size()); }

  MatrixXd mass_matrix;  // symmetric
  VectorXd bias;         // h(q, v)
  std::vector<FrameKinematics> frames;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int nv_ = 0;
};

/// Pinocchio's log3 (the rotation vector of R) [rad].
Eigen::Vector3d log3(const Eigen::Matrix3d& rotation);

}  // namespace ghc_engine
