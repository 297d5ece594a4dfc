// Per-iteration progress of a Ceres solve (the calibration tool's long work shows progress), and
// the solve the least-squares calibrations share.
#pragma once

#include <chrono>
#include <iomanip>
#include <ostream>
#include <string>

#include <ceres/ceres.h>

#include "reflex/calib/log_data.h"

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

// The IMU calibration's and the dynamics identification's solve: dense normal equations (a few to
// a few tens of parameters), converged to the tolerances the known-answer tests need, 2 threads,
// per-iteration progress on `progress` (null: quiet). Stores the solve's wall time and iteration
// count; throws CalibError("<what> did not converge: ...") when the solution is not usable.
struct SolveStats {
  double solve_time_s = 0.0;
  int iterations = 0;
};
inline ceres::Solver::Summary solve_least_squares(ceres::Problem& problem, int max_iterations,
                                                  std::ostream* progress, bool show_step,
                                                  const std::string& what, SolveStats& stats) {
  SolverProgress cb(progress, show_step);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.max_num_iterations = max_iterations;
  so.function_tolerance = 1e-16;
  so.gradient_tolerance = 1e-16;
  so.parameter_tolerance = 1e-14;
  so.num_threads = 2;
  so.callbacks.push_back(&cb);
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  const auto t0 = std::chrono::steady_clock::now();
  ceres::Solve(so, &problem, &summary);
  stats.solve_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  stats.iterations = static_cast<int>(summary.iterations.size()) - 1;
  if (!summary.IsSolutionUsable()) throw CalibError(what + " did not converge: " + summary.message);
  return summary;
}

}  // namespace reflex::calib
