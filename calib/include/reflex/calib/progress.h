// Per-iteration progress of a Ceres solve (the calibration tool's long work shows progress).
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

}  // namespace reflex::calib
