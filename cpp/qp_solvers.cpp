// The tick's QP solvers by name.
#include <stdexcept>

#include "daqp_solver.hpp"
#include "dual_active_set.hpp"
#include "qp_solver.hpp"

namespace ghc_engine {

const std::vector<std::string>& qp_solver_names() {
  static const std::vector<std::string> names{"dual_active_set", "daqp"};
  return names;
}

std::unique_ptr<QPSolver> make_qp_solver(const std::string& name) {
  if (name == "dual_active_set") return std::make_unique<DualActiveSetSolver>();
  if (name == "daqp") return std::make_unique<DaqpSolver>();
  throw std::invalid_argument("solver must be 'dual_active_set' or 'daqp', got '" + name + "'");
}

}  // namespace ghc_engine
