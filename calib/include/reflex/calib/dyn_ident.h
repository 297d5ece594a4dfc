// Dynamics parameter identification from an excitation log: tau_m - J_x_qa^T g_x = Y_tau theta
// (eq. 1 with F_ext = 0, in actuated-joint coordinates), with the core's regressor, the measured
// motor torques and zero-phase filtered joint signals. Bounded least squares (Ceres): masses,
// inertias and friction >= 0. The Coulomb sign is the model's smooth tanh(qd / eps).
#pragma once

#include <array>
#include <ostream>

#include "reflex/calib/log_data.h"
#include "reflex/calib/signal.h"
#include "reflex/calib/trajectory.h"
#include "reflex/core/model.h"

namespace reflex::calib {

struct DynIdentOptions {
  TrajectoryOptions trajectory{};
  double trim_s = 0.25;             // [s] dropped at both ends (filter edge effects), >= 0
  double holdout_fraction = 0.25;   // last part of the log kept for validation, (0, 0.9)
  double min_duration_s = 4.0;      // [s] shortest usable identification part
  // Excitation gate: condition number of the column-normalised regressor (rank-deficient or
  // ill-conditioned -> not exciting enough).
  double max_condition = 1e4;
  int max_iterations = 200;
  double min_inertial = 1e-6;       // [kg m^2, kg] lower bound of theta1..5, > 0 (robot files need > 0)
};

struct DynIdentResult {
  core::DynamicsConfig dynamics{};  // the robot file's dynamics with theta replaced
  core::VecP theta = core::VecP::Zero();
  core::VecP std_theta = core::VecP::Zero();      // absolute 1-sigma
  core::VecP rel_std_theta = core::VecP::Zero();  // std / |theta| (inf for theta = 0)
  std::array<bool, core::kNumParams> at_bound{};  // theta held at its lower bound
  double condition_raw = 0.0;     // cond(Y) of the stacked regressor
  double condition_scaled = 0.0;  // cond(Y D), columns normalised to unit length
  std::array<FitQuality, 3> train{}, validation{};  // per joint, model vs measured torque
  double validation_nrmse_mean = 0.0;
  int iterations = 0;
  double solve_time_s = 0.0, total_time_s = 0.0;
  std::size_t n_train = 0, n_validation = 0;
};

DynIdentResult identify_dynamics(const core::Model& model, const LogData& log,
                                 const DynIdentOptions& opt, std::ostream* progress);

void print_report(const DynIdentResult& r, std::ostream& os);

// Names of the 17 regressor columns, e.g. "th1", "chain2.viscous_passive".
const char* param_name(int i);

}  // namespace reflex::calib
