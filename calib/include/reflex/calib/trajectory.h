// Platform trajectory from the encoders for offline calibration: the active-joint angles are
// low-passed without phase lag (forward-backward Butterworth), differentiated, and mapped to the
// platform by forward kinematics (pose), differential kinematics (xd = J_x_qa qd_a) and its time
// derivative (xdd = J_x_qa (qdd_a - Jd_qa_x xd)). Non-causal, which is allowed offline.
#pragma once

#include <string>
#include <vector>

#include "reflex/calib/log_data.h"
#include "reflex/core/model.h"

namespace reflex::calib {

struct TrajectoryOptions {
  double cutoff_hz = 30.0;  // [Hz] low-pass cutoff of the zero-phase filter, (0, fs/2)
  int order = 4;            // Butterworth order per pass (2, 4, 6, 8); zero-phase doubles it
  double max_jitter = 0.05; // [-] largest allowed |utime - grid time| / period of a joint sample
  // Dropped joint samples (e.g. a logger that could not keep up): gaps up to max_gap_s are
  // bridged by linear interpolation for the filter, and every sample within gap_guard_s of a gap
  // is excluded from fitting. Longer gaps are an error.
  double max_gap_s = 0.05;  // [s] >= 0
  double gap_guard_s = 0.1; // [s] >= 0
  // Also low-pass tau_m? Off: the Coulomb terms make tau_m step at velocity reversals, and a
  // filtered torque no longer matches the unfiltered regressor there. The LS averages the
  // torque noise instead.
  bool filter_torque = false;
};

struct PlatformTrajectory {
  std::int64_t t0_us = 0;  // [us] utime of sample 0
  double h_s = 1e-3;       // [s] sample period (uniform grid)
  std::vector<core::Vec3> q_a, qd_a, qdd_a;  // filtered joint angles and derivatives [rad, /s, /s^2]
  std::vector<core::Vec3> tau_m_Nm;          // (filtered) measured motor torques
  std::vector<core::Vec3> x, xd, xdd;        // platform pose, velocity, acceleration (world 0)
  std::vector<char> valid;    // sample measured and not near a gap: usable for fitting
  std::vector<int> source;    // index into the joint samples, -1 for an interpolated sample
  std::size_t n_missing = 0;  // grid samples bridged by interpolation
  std::size_t size() const { return x.size(); }
  double time_s(std::size_t i) const { return static_cast<double>(i) * h_s; }
};

// Forward kinematics robust to the seed: first from x_inout (the previous sample's pose) if
// use_seed, then from home and a coarse task-space grid. A solution is accepted only if the
// closed-form IK of it reproduces q_a (the robot's assembly mode, not another Newton root).
// Returns false if no seed converged; x_inout is then unchanged.
bool robust_forward_kinematics(const core::Model& model, const core::Vec3& q_a, bool use_seed,
                               core::Vec3& x_inout);

// Throws CalibError on irregular sampling, a gap longer than max_gap_s or a failed forward kinematics (naming the sample).
PlatformTrajectory platform_trajectory(const core::Model& model,
                                       const std::vector<JointSample>& joints,
                                       const TrajectoryOptions& opt);

// The same arrays from the simulator's ground truth (REFLEX_TRUTH: pose, velocity and the
// instantaneous acceleration at t_k, the torque applied from t_k on), unfiltered. For measuring
// the model's own error floor on sim logs, below which no signal processing can go. Samples the
// logger dropped are not valid (nor the next one). Throws CalibError if there is no truth or a
// sample is off the grid.
PlatformTrajectory truth_trajectory(const core::Model& model, const std::vector<TruthSample>& truth);

}  // namespace reflex::calib
