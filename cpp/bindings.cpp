// The Python module ghc_gym.controller._engine: one GHC tick per call.
#include <nanobind/nanobind.h>
#include <nanobind/eigen/dense.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/variant.h>
#include <nanobind/stl/vector.h>

#include "ghc_tick.hpp"
#include "qp_solver.hpp"
#include "solver_comparison.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using ghc_engine::GHCTick;

using Vector = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using MutableVector = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Matrix = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

namespace {

Eigen::VectorXd to_vector(const Vector& a) {
  return Eigen::Map<const Eigen::VectorXd>(a.data(), static_cast<Eigen::Index>(a.shape(0)));
}

/// The array's entries in place (no copy).
Eigen::Map<const Eigen::VectorXd> view(const Vector& a) {
  return {a.data(), static_cast<Eigen::Index>(a.shape(0))};
}

GHCTick* make_tick(GHCTick* self, nb::bytes model_text, const std::vector<int>& frame_ids,
                   const std::vector<ghc_engine::TaskLaw>& laws, bool has_limits, Vector q_min, Vector q_max,
                   Vector v_max, Vector tau_max, Vector braking_acceleration,
                   std::tuple<bool, bool, bool> enabled, std::vector<double> settings, const std::string& solver) {
  ghc_engine::LimitSpec limits;
  if (has_limits) {
    limits.q_min = to_vector(q_min);
    limits.q_max = to_vector(q_max);
    limits.v_max = to_vector(v_max);
    limits.tau_max = to_vector(tau_max);
    limits.braking_acceleration = to_vector(braking_acceleration);
    std::tie(limits.position, limits.velocity, limits.torque) = enabled;
  }
  if (settings.size() != 11) throw std::invalid_argument("settings must have 11 entries");
  ghc_engine::Settings s;
  s.dt = settings[0];
  s.regularization = settings[1];
  s.torque_regularization = settings[2];
  s.damping = settings[3];
  s.slack_weight = settings[4];
  s.eps = settings[5];
  s.max_task_acceleration = settings[6];
  s.active_tol = settings[7];
  s.torque_tol = settings[8];
  s.torque_rel_tol = settings[9];
  s.penalty_growth = settings[10];
  return new (self) GHCTick(std::string(model_text.c_str(), model_text.size()), frame_ids, laws, has_limits,
                            std::move(limits), s, ghc_engine::make_qp_solver(solver));
}

}  // namespace

NB_MODULE(_engine, m) {
  m.doc() = "The compiled GHC control tick of ghc_gym (Pinocchio dynamics, a dual active-set QP).";
  m.def(
      "generalized_projectors",
      [](Matrix jacobian, Matrix alpha, const std::vector<int>& dims, double eps) {
        const int nt = static_cast<int>(dims.size());
        if (alpha.shape(0) != static_cast<size_t>(nt) || alpha.shape(1) != static_cast<size_t>(nt)) {
          throw std::invalid_argument("alpha must be (n_tasks, n_tasks)");
        }
        std::vector<int> row_start{0};
        for (int d : dims) row_start.push_back(row_start.back() + d);
        if (jacobian.shape(0) != static_cast<size_t>(row_start.back())) {
          throw std::invalid_argument("jacobian must have sum(dims) rows");
        }
        using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
        const Eigen::MatrixXd J = Eigen::Map<const RowMajor>(
            jacobian.data(), static_cast<Eigen::Index>(jacobian.shape(0)), static_cast<Eigen::Index>(jacobian.shape(1)));
        const Eigen::Map<const RowMajor> a(alpha.data(), nt, nt);
        const int n_joints = static_cast<int>(jacobian.shape(1));
        std::vector<Eigen::MatrixXd> out(nt, Eigen::MatrixXd(n_joints, n_joints));
        ghc_engine::ProjectorWork work;
        work.reserve(n_joints, nt);
        ghc_engine::generalized_projectors(J, row_start, a, eps, out, work);
        const size_t n = jacobian.shape(1);
        auto* data = new double[nt * n * n];
        for (int i = 0; i < nt; ++i) {
          Eigen::Map<RowMajor>(data + i * n * n, n, n) = out[i];
        }
        nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<double*>(p); });
        return nb::ndarray<nb::numpy, double, nb::ndim<3>>(data, {static_cast<size_t>(nt), n, n}, owner);
      },
      "jacobian"_a, "alpha"_a, "task_dims"_a, "eps"_a,
      "The generalized projectors of the compiled engine (Algorithms 1 and 2), (nt, n, n).");
  m.def(
      "solve_recorded",
      [](const std::string& solver, const Eigen::MatrixXd& P, const Eigen::VectorXd& c, const Eigen::MatrixXd& G,
         const Eigen::VectorXd& h, int diagonal_tail, int tail_bounds_row, int repeats) {
        const auto r = ghc_engine::solve_recorded(solver, P, c, G, h, diagonal_tail, tail_bounds_row, repeats);
        return std::make_tuple(r.status, Eigen::VectorXd(r.x), r.seconds, r.n_active, r.iterations);
      },
      "solver"_a, "P"_a, "c"_a, "G"_a, "h"_a, "diagonal_tail"_a, "tail_bounds_row"_a, "repeats"_a,
      "A recorded QP (minimise 1/2 x'Px + c'x, Gx <= h) solved by 'dual_active_set', 'daqp' or 'eiquadprog', "
      "timed in C++: (status, x, median seconds over the repeats, active constraints, iterations).");
  m.def("qp_solver_names", &ghc_engine::qp_solver_names, "The compiled QP solvers, the default first.");
  using namespace ghc_engine;
  nb::class_<ForceGains>(m, "ForceGains", "The PI force law of eq. 3 (ForceTask's gains).")
      .def(nb::init<>())
      .def_rw("kp", &ForceGains::kp)
      .def_rw("ki", &ForceGains::ki)
      .def_rw("kd_velocity", &ForceGains::kd_velocity)
      .def_rw("integral_limit", &ForceGains::integral_limit)
      .def_rw("wrench_in_dynamics", &ForceGains::wrench_in_dynamics);
  nb::class_<FramePositionLaw>(m, "FramePositionLaw", "FramePositionTask's compiled law.")
      .def(nb::init<>())
      .def_rw("frame", &FramePositionLaw::frame)
      .def_rw("axes", &FramePositionLaw::axes)
      .def_rw("kp", &FramePositionLaw::kp)
      .def_rw("kd", &FramePositionLaw::kd);
  nb::class_<FrameOrientationLaw>(m, "FrameOrientationLaw", "FrameOrientationTask's compiled law.")
      .def(nb::init<>())
      .def_rw("frame", &FrameOrientationLaw::frame)
      .def_rw("kp", &FrameOrientationLaw::kp)
      .def_rw("kd", &FrameOrientationLaw::kd);
  nb::class_<PostureLaw>(m, "PostureLaw", "PostureTask's compiled law.")
      .def(nb::init<>())
      .def_rw("kp", &PostureLaw::kp)
      .def_rw("kd", &PostureLaw::kd);
  nb::class_<ForceLaw>(m, "ForceLaw", "ForceTask's compiled law.")
      .def(nb::init<>())
      .def_rw("frame", &ForceLaw::frame)
      .def_rw("direction", &ForceLaw::direction)
      .def_rw("gains", &ForceLaw::gains);
  nb::class_<HybridForcePositionLaw>(m, "HybridForcePositionLaw", "HybridForcePositionTask's compiled law.")
      .def(nb::init<>())
      .def_rw("frame", &HybridForcePositionLaw::frame)
      .def_rw("axes", &HybridForcePositionLaw::axes)
      .def_rw("kp", &HybridForcePositionLaw::kp)
      .def_rw("kd", &HybridForcePositionLaw::kd)
      .def_rw("gains", &HybridForcePositionLaw::gains);
  nb::class_<DistanceLaw>(m, "DistanceLaw", "DistanceTask's compiled law.")
      .def(nb::init<>())
      .def_rw("frame", &DistanceLaw::frame)
      .def_rw("safe_distance", &DistanceLaw::safe_distance)
      .def_rw("kp", &DistanceLaw::kp)
      .def_rw("kd", &DistanceLaw::kd)
      .def_rw("min_distance", &DistanceLaw::min_distance);
  nb::class_<JointLimitLaw>(m, "JointLimitLaw", "JointLimitTask's compiled law.")
      .def(nb::init<>())
      .def_rw("lower", &JointLimitLaw::lower)
      .def_rw("upper", &JointLimitLaw::upper)
      .def_rw("kp", &JointLimitLaw::kp)
      .def_rw("kd", &JointLimitLaw::kd);
  nb::class_<ExternalLaw>(m, "ExternalLaw", "A task without a compiled law: its rows computed in Python.")
      .def(nb::init<>())
      .def_rw("dim", &ExternalLaw::dim);
  nb::class_<GHCTick>(m, "GHCTick")
      .def("__init__", &make_tick, "model_text"_a, "frame_ids"_a, "laws"_a, "has_limits"_a, "q_min"_a,
           "q_max"_a, "v_max"_a, "tau_max"_a, "braking_acceleration"_a, "enabled"_a, "settings"_a,
           "solver"_a = "dual_active_set")
      .def(
          "compute",
          [](GHCTick& self, Vector q, Vector v, Matrix alpha, MutableVector params, nb::object contact,
             MutableVector out) {
            const int n = self.nv();
            const int nt = self.n_tasks();
            if (q.shape(0) != static_cast<size_t>(n) || v.shape(0) != static_cast<size_t>(n)) {
              throw std::invalid_argument("q and v must have one entry per joint");
            }
            if (alpha.shape(0) != static_cast<size_t>(nt) || alpha.shape(1) != static_cast<size_t>(nt)) {
              throw std::invalid_argument("alpha must be (n_tasks, n_tasks)");
            }
            if (out.shape(0) != static_cast<size_t>(self.layout().size)) {
              throw std::invalid_argument("out has the wrong size");
            }
            const double* contact_ptr = nullptr;
            Vector contact_array;
            if (!contact.is_none()) {
              contact_array = nb::cast<Vector>(contact);
              if (contact_array.shape(0) != static_cast<size_t>(n)) {
                throw std::invalid_argument("contact torque must have one entry per joint");
              }
              contact_ptr = contact_array.data();
            }
            const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>
                a(alpha.data(), nt, nt);
            const auto status = self.compute(view(q), view(v), a, params.data(), contact_ptr,
                                             out.data());
            return static_cast<int>(status);
          },
          "q"_a, "v"_a, "alpha"_a, "params"_a, "contact_torque"_a.none(), "out"_a,
          "One tick; returns the status code and fills `out` (see `layout`).")
      .def(
          "kinematics",
          [](GHCTick& self, Vector q, Vector v, MutableVector out) {
            const int n = self.nv();
            if (q.shape(0) != static_cast<size_t>(n) || v.shape(0) != static_cast<size_t>(n)) {
              throw std::invalid_argument("q and v must have one entry per joint");
            }
            if (out.shape(0) != static_cast<size_t>(self.kinematics_size())) {
              throw std::invalid_argument("out must have kinematics_size entries");
            }
            self.kinematics(view(q), view(v), out.data());
          },
          "q"_a, "v"_a, "out"_a,
          "M, h and the tracked frames' kinematics at (q, v) into `out`; the next compute at the "
          "same state reuses them.")
      .def_prop_ro("kinematics_size", &GHCTick::kinematics_size)
      .def_prop_ro("n_params", &GHCTick::n_params)
      .def_prop_ro(
          "inputs",
          [](const GHCTick& self) {
            nb::list tasks;
            for (const TaskSpec& t : self.tasks()) {
              nb::list fields;
              for (std::size_t k = 0; k < t.inputs.size(); ++k) {
                const InputField& f = t.inputs[k];
                fields.append(nb::make_tuple(f.name, f.rows, f.cols, f.written, t.offset + t.input_offsets[k]));
              }
              tasks.append(fields);
            }
            return tasks;
          },
          "Per task, its inputs in the parameter vector: (name, rows, cols, written back, offset).")
      .def_prop_ro("layout",
                   [](const GHCTick& self) {
                     const auto& l = self.layout();
                     nb::dict d;
                     d["tau"] = l.tau;
                     d["qdd"] = l.qdd;
                     d["qdd_task"] = l.qdd_task;
                     d["slack"] = l.slack;
                     d["task_errors"] = l.task_errors;
                     d["acceleration_errors"] = l.acceleration_errors;
                     d["projectors"] = l.projectors;
                     d["times"] = l.times;
                     d["stats"] = l.stats;
                     d["active"] = l.active;
                     d["size"] = l.size;
                     return d;
                   })
      .def(
          "last_problem",
          [](const GHCTick& self) {
            return std::make_tuple(Eigen::MatrixXd(self.qp_cost()), Eigen::VectorXd(self.qp_linear()),
                                   Eigen::MatrixXd(self.qp_constraints()), Eigen::VectorXd(self.qp_bounds()));
          },
          "The last QP (P, c, G, h) over [xi; s]: minimise 1/2 x^T P x + c^T x, G x <= h.")
      .def_prop_ro("nv", &GHCTick::nv)
      .def_prop_ro("n_tasks", &GHCTick::n_tasks);
}
