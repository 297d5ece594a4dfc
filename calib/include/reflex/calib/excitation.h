// Optimised excitation trajectory for dynamics identification (standard practice, Swevers et
// al. 1997: periodic, band-limited excitation with the Fourier coefficients as design
// variables). The task-space Fourier series of core::FourierTrajectory is shaped so that the
// stacked, column-normalised regressor of theta1..5 and the 12 friction values (Model::
// regressor_tau, the one `reflex-calib dynamics` solves with) is as well conditioned as possible,
// within the task space, the singularity guards (min_det_dk / min_det_ik of the robot file) and
// the speed and acceleration limits.
//
// Criterion: log cond(Y D), D normalising the columns, over one period of the (unwindowed)
// series; limits enter as quadratic penalties on samples of the period and of both window ramps,
// with margins. L-BFGS (Ceres GradientProblemSolver) with central-difference gradients, from
// several random starts; the result is then checked at 1 kHz with the exact limits
// (check_trajectory, check_motion_limits) and shrunk until it passes.
#pragma once

#include <ostream>
#include <string>

#include "reflex/core/model.h"
#include "reflex/core/trajectory.h"

namespace reflex::calib {

struct ExcitationOptions {
  // Centre, base frequency, harmonics, duration, ramp; amplitude and seed give the random starts.
  core::FourierConfig fourier{};
  core::MotionLimits limits{};     // the scenario's trajectory limits
  double limit_margin = 0.92;      // optimise within this fraction of the motion limits, (0, 1]
  double det_margin = 0.04;        // added to min_det_dk and min_det_ik, >= 0
  double radius_margin_m = 0.015;  // [m] kept from max_radius_m
  double angle_margin_rad = 1.5 * core::kDegToRad;  // [rad] kept from max_phi and the q_a range
  // As `reflex-calib dynamics` (DynIdentOptions::fix_platform_mass): theta4 is not identifiable
  // from torques (dyn_ident.h), so it is left out of the criterion; with it the condition number
  // is set by the chains' tiny length differences, not by the trajectory.
  bool fix_platform_mass = true;
  int starts = 4;                  // random starts, seeds seed, seed + 1, ...
  int max_iterations = 150;        // L-BFGS iterations per start
  int samples_per_period = 240;    // criterion and limit samples on one period
  double penalty_weight = 300.0;   // weight of the squared (normalised) limit violations
  // For the report: the part `reflex-calib dynamics` identifies from by default, and the torque
  // noise for the predicted relative standard deviations.
  double holdout_fraction = 0.25;
  double trim_s = 0.25;
  double torque_noise_Nm = 0.02;
};

struct ExcitationQuality {
  double condition_scaled = 0.0;  // cond(Y D) over the identification part, 1 kHz
  double condition_period = 0.0;  // the criterion: one period of the series
  // 1-sigma of each parameter from the torque noise alone: torque_noise * sqrt(diag G^-1).
  core::VecP predicted_std = core::VecP::Zero();
  double v_max = 0, a_max = 0, w_max = 0, alpha_max = 0;      // peaks [m/s, m/s^2, rad/s, rad/s^2]
  double min_det_dk = 0, min_det_ik = 0, max_radius = 0, max_abs_phi = 0;  // along the path
};

struct ExcitationResult {
  core::FourierConfig fourier{};  // with the optimised explicit coefficients
  ExcitationQuality start{};      // the random trajectory of `seed` (FourierTrajectory's own)
  ExcitationQuality optimised{};
  int best_start = 0, iterations = 0;
  double shrink = 1.0;            // factor applied after the solve to meet the exact limits
  double time_s = 0.0;
};

// Throws CalibError if no start gives a trajectory within the limits.
ExcitationResult optimise_excitation(const core::Model& model, const ExcitationOptions& opt,
                                     std::ostream* progress);

// Quality figures of a trajectory (limits, conditioning over [trim, (1 - holdout) T] at 1 kHz).
ExcitationQuality excitation_quality(const core::Model& model, const core::FourierTrajectory& traj,
                                     const ExcitationOptions& opt);

void print_report(const ExcitationResult& r, std::ostream& os);

// The scenario file's `trajectory:` block (type fourier, limits, explicit coefficients).
std::string excitation_yaml(const ExcitationResult& r, const core::MotionLimits& lim);

}  // namespace reflex::calib
