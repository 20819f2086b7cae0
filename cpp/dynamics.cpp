#include "dynamics.hpp"

// Pinocchio 4's header layout.
#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/serialization.hpp>
#include <stdexcept>

namespace ghc_engine {

struct Dynamics::Impl {
  pinocchio::Model model;
  std::unique_ptr<pinocchio::Data> data;
  std::vector<pinocchio::FrameIndex> frame_ids;
  VectorXd zero;
};

Dynamics::Dynamics(const std::string& model_text, const std::vector<int>& frame_ids)
    : impl_(std::make_unique<Impl>()) {
  impl_->model.loadFromString(model_text);
  if (impl_->model.nq != impl_->model.nv) {
    throw std::invalid_argument("the compiled engine supports joints with nq == nv only");
  }
  impl_->data = std::make_unique<pinocchio::Data>(impl_->model);
  nv_ = impl_->model.nv;
  impl_->zero = VectorXd::Zero(nv_);
  for (int id : frame_ids) {
    if (id < 0 || id >= static_cast<int>(impl_->model.nframes)) {
      throw std::invalid_argument("frame index out of range");
    }
    impl_->frame_ids.push_back(static_cast<pinocchio::FrameIndex>(id));
  }
  mass_matrix = MatrixXd::Zero(nv_, nv_);
  bias = VectorXd::Zero(nv_);
  frames.resize(frame_ids.size());
  for (auto& f : frames) f.jacobian = Matrix6Xd::Zero(6, nv_);
}

Dynamics::~Dynamics() = default;

void Dynamics::compute(const VectorXd& q, const VectorXd& v) {
  auto& model = impl_->model;
  auto& data = *impl_->data;
  pinocchio::crba(model, data, q);
  mass_matrix = data.M.selfadjointView<Eigen::Upper>();
  pinocchio::nonLinearEffects(model, data, q, v);
  bias = data.nle;
  pinocchio::forwardKinematics(model, data, q, v, impl_->zero);
  pinocchio::computeJointJacobians(model, data);
  const auto lwa = pinocchio::LOCAL_WORLD_ALIGNED;
  for (std::size_t k = 0; k < impl_->frame_ids.size(); ++k) {
    const auto fid = impl_->frame_ids[k];
    FrameKinematics& f = frames[k];
    const pinocchio::SE3& pose = pinocchio::updateFramePlacement(model, data, fid);
    f.position = pose.translation();
    f.rotation = pose.rotation();
    f.jacobian.setZero();
    pinocchio::getFrameJacobian(model, data, fid, lwa, f.jacobian);
    f.jdot_v = pinocchio::getFrameClassicalAcceleration(model, data, fid, lwa).toVector();
    f.velocity.noalias() = f.jacobian * v;
  }
}

Eigen::Vector3d log3(const Eigen::Matrix3d& rotation) { return pinocchio::log3(rotation); }

}  // namespace ghc_engine
