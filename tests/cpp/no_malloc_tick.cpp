// The compiled tick with heap allocation forbidden around every `GHCTick::compute` (Eigen's
// EIGEN_RUNTIME_NO_MALLOC): every task law, the limits, contact torques, and priorities that
// take both of W's factorisations (Cholesky, and the eigen-decomposition of a singular W).
//
//   no_malloc_tick INPUT TICKS SEED
//
// INPUT holds, a line each: the path of a Pinocchio model (`Model.saveToString()`), the tracked
// frame index, then q_min, q_max, v_max, tau_max, braking_acceleration (n values each).
// Prints the counts of what the ticks covered; exits non-zero if an allocation (or any Eigen
// assertion) happened.
#include <Eigen/Core>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "ghc_tick.hpp"

using namespace ghc_engine;

namespace {
VectorXd read_vector(std::istream& in) {
  std::string line;
  std::getline(in, line);
  std::istringstream values(line);
  std::vector<double> xs;
  for (double x; values >> x;) xs.push_back(x);
  return Eigen::Map<VectorXd>(xs.data(), static_cast<Eigen::Index>(xs.size()));
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::cerr << "usage: no_malloc_tick INPUT TICKS SEED\n";
    return 2;
  }
  std::ifstream input(argv[1]);
  std::string model_path;
  std::getline(input, model_path);
  int frame_id = 0;  // Pinocchio's index of the tracked frame
  {
    std::string line;
    std::getline(input, line);
    frame_id = std::stoi(line);
  }
  const int frame = 0;  // the laws' index among the tracked frames
  LimitSpec limits;
  limits.q_min = read_vector(input);
  limits.q_max = read_vector(input);
  limits.v_max = read_vector(input);
  limits.tau_max = read_vector(input);
  limits.braking_acceleration = read_vector(input);
  std::ifstream model_file(model_path);
  const std::string model_text((std::istreambuf_iterator<char>(model_file)), std::istreambuf_iterator<char>());
  const int ticks = std::stoi(argv[2]);
  std::mt19937 rng(static_cast<unsigned>(std::stoi(argv[3])));
  std::uniform_real_distribution<double> unit(0.0, 1.0);

  const int n = static_cast<int>(limits.q_min.size());
  std::vector<TaskLaw> laws;
  laws.push_back(FramePositionLaw{frame, {0, 1, 2}, 100.0, 20.0});
  laws.push_back(FrameOrientationLaw{frame, 50.0, 14.0});
  laws.push_back(PostureLaw{25.0, 10.0});
  laws.push_back(ForceLaw{frame, Eigen::Vector3d(0.0, 0.0, -1.0), ForceGains{1.0, 2.0, 5.0, 10.0, true}});
  laws.push_back(HybridForcePositionLaw{frame, Eigen::Matrix3d::Identity(), 100.0, 20.0,
                                        ForceGains{1.0, 2.0, 5.0, 10.0, false}});
  laws.push_back(DistanceLaw{frame, 0.2, 200.0, 30.0});
  const VectorXd margin = 0.1 * (limits.q_max - limits.q_min);
  laws.push_back(JointLimitLaw{limits.q_min + margin, limits.q_max - margin, 100.0, 20.0});
  laws.push_back(ExternalLaw{2});

  GHCTick tick(model_text, {frame_id}, laws, true, limits, Settings{});
  const int nt = tick.n_tasks();
  std::vector<double> params(tick.n_params()), out(tick.layout().size), kinematics(tick.kinematics_size());
  VectorXd q(n), v(n), contact(n);
  RowMatrixXd alpha(nt, nt);
  int cholesky = 0, singular = 0, with_active = 0, with_contact = 0, optimal = 0;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int t = 0; t < ticks; ++t) {
    for (int j = 0; j < n; ++j) {
      q[j] = limits.q_min[j] + (limits.q_max[j] - limits.q_min[j]) * unit(rng);
      v[j] = (2.0 * unit(rng) - 1.0) * 1.3 * limits.v_max[j];  // past v_max now and then
      contact[j] = 5.0 * (2.0 * unit(rng) - 1.0);
    }
    for (double& p : params) p = 2.0 * unit(rng) - 1.0;
    for (int i = 0; i < nt; ++i) {
      for (int j = 0; j < nt; ++j) {
        const double draw = unit(rng);  // strict, non-strict and deleted priorities
        alpha(i, j) = i == j ? 1.0 : (draw < 0.3 ? 0.0 : draw < 0.6 ? 1.0 : unit(rng));
      }
    }
    if (t % 7 == 0) alpha.setZero();  // every task deleted: W = 0
    const bool use_contact = t % 2 == 0;
    // The kinematics call first when a Python task reads them, as the engine does.
    if (t % 3 == 0) tick.kinematics(q, v, kinematics.data());
    const TickStatus status =
        tick.compute(q, v, alpha, params.data(), use_contact ? contact.data() : nullptr, out.data());
    optimal += status == TickStatus::kOptimal ? 1 : 0;
    const double* stats = out.data() + tick.layout().stats;
    (static_cast<int>(stats[2]) == n ? cholesky : singular) += 1;
    with_active += stats[1] > 0 ? 1 : 0;
    with_contact += use_contact ? 1 : 0;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  std::cout << "ticks " << ticks << " optimal " << optimal << " cholesky " << cholesky << " singular " << singular
            << " active " << with_active << " contact " << with_contact << "\n";
  return 0;
}
