// Per-iteration progress of a Ceres solve (the calibration tool's long work shows progress), and
// the solver settings the least-squares calibrations share.
#pragma once

#include <iomanip>
#include <ostream>

#include <ceres/ceres.h>

namespace reflex::calib {

class SolverProgress : public ceres::IterationCallback {
 public:
  // os may be null (quiet); show_step adds the step norm to each line.
  SolverProgress(std::ostream* os, bool show_step) : os_(os), show_step_(show_step) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (os_) {
      *os_ << "  iter " << std::setw(3) << s.iteration << "  cost " << std::scientific
           << std::setprecision(6) << s.cost << std::setprecision(2);
      if (show_step_) *os_ << "  |step| " << s.step_norm;
      *os_ << "  |grad| " << s.gradient_max_norm << std::defaultfloat << "\n";
    }
    return ceres::SOLVER_CONTINUE;
  }

 private:
  std::ostream* os_;
  bool show_step_;
};

// The IMU calibration's and the dynamics identification's solver: dense normal equations (a few
// to a few tens of parameters), converged to the tolerances the known-answer tests need, 2
// threads, with per-iteration progress on `progress` (its lifetime: the solve's).
inline ceres::Solver::Options least_squares_options(int max_iterations, SolverProgress* progress) {
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.max_num_iterations = max_iterations;
  so.function_tolerance = 1e-16;
  so.gradient_tolerance = 1e-16;
  so.parameter_tolerance = 1e-14;
  so.num_threads = 2;
  so.callbacks.push_back(progress);
  return so;
}

}  // namespace reflex::calib
