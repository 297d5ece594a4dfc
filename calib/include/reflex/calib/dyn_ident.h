// Dynamics parameter identification from an excitation log: tau_m - J_x_qa^T g_x = Y_tau theta
// (eq. 1 with F_ext = 0, in actuated-joint coordinates), with the core's regressor, the measured
// motor torques and zero-phase filtered joint signals. Bounded least squares (Ceres): masses,
// inertias and friction >= 0. The Coulomb sign is the model's smooth tanh(qd / eps).
//
// theta4 (platform mass) is not identifiable from motor torques: a point mass m at each of the
// three coupling joints C_i moves exactly like a mass at the tip of each link 2, so theta and
// theta + a (l1^2 + l2^2, l2^2, l1 l2, -3, -3 r^2) give the same torques for identical chains
// (r the platform joint radius). The bench's per-chain length differences (< 0.1 %) leave that
// direction with ~1e-8 of the regressor's next eigenvalue: no excitation can fix it. By default
// theta4 is therefore held at the robot file's value (weigh the platform) and the other 16 are
// identified; the base parameters theta_j + theta4 v_j / 3 are what the data determine.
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
  // Hold theta4 at the robot file's value (see above); false: identify all 17 (ill-conditioned).
  bool fix_platform_mass = true;
  // Where in the sample period the logged torque acts: the model at t_k is compared with
  // (1 - s) tau_k + s tau_{k-1}. 0: tau_k measured at t_k (joints_t's stamp; synthetic logs);
  // 0.5: tau_k is a command held over the following period (zero-order hold, centred h/2 after
  // its stamp), as the sim bridge publishes it. [samples] in [0, 1]
  double torque_hold_shift = 0.0;
  // Parallel filtering (Gautier): the same zero-phase low-pass applied to the torques and to every
  // regressor column, so the fitted equation stays exact (the filter is linear) while the torque's
  // content above the joint signals' cutoff (controller reaction to encoder noise, Coulomb steps)
  // leaves both sides alike. Uses trajectory.cutoff_hz / order.
  bool parallel_filter = true;
  // Sim logs only: identify from REFLEX_TRUTH (state at t_k, applied torque; no filter, no hold)
  // instead of the encoders and the logged torque. What remains is the model's own error.
  bool from_truth = false;
};

struct DynIdentResult {
  core::DynamicsConfig dynamics{};  // the robot file's dynamics with theta replaced
  core::VecP theta = core::VecP::Zero();
  core::VecP std_theta = core::VecP::Zero();      // absolute 1-sigma
  core::VecP rel_std_theta = core::VecP::Zero();  // std / |theta| (inf for theta = 0)
  std::array<bool, core::kNumParams> at_bound{};  // theta held at its lower bound
  std::array<bool, core::kNumParams> fixed{};     // held at the robot file's value (theta4)
  double condition_raw = 0.0;     // cond(Y) of the stacked regressor
  double condition_scaled = 0.0;  // cond(Y D), columns normalised to unit length (free parameters)
  double condition_all_scaled = 0.0;  // the same with theta4 free as well (see above)
  std::array<FitQuality, 3> train{}, validation{};  // per joint, model vs measured torque
  double validation_nrmse_mean = 0.0;
  double torque_hold_shift = 0.0;      // [samples] the timing used (given or estimated)
  bool torque_hold_estimated = false;  // found by estimate_torque_hold
  int hold_evaluations = 0;            // identifications run by that search
  int iterations = 0;
  double solve_time_s = 0.0, total_time_s = 0.0;
  std::size_t n_train = 0, n_validation = 0;
};

DynIdentResult identify_dynamics(const core::Model& model, const LogData& log,
                                 const DynIdentOptions& opt, std::ostream* progress);

// The torque timing from the data: the hold shift s in [0, 1] (see DynIdentOptions) whose
// identification fits the torques best (sum over the joints of the identification part's torque
// MSE), by a 0.1-sample grid and a golden-section refinement to 0.005 samples around the best
// grid point; returns that identification. Sub-sample timing matters for the small terms: with the
// sim's zero-order-hold torque a 0.1-sample error moves the active viscous friction by several
// times its value. Analogous to the IMU time offset of `reflex-calib imu --time-offset`.
DynIdentResult identify_dynamics_estimating_hold(const core::Model& model, const LogData& log,
                                                 DynIdentOptions opt, std::ostream* progress);

void print_report(const DynIdentResult& r, std::ostream& os);

// Names of the 17 regressor columns, e.g. "th1", "chain2.viscous_passive".
const char* param_name(int i);

}  // namespace reflex::calib
