// IMU mounting calibration, paper eq. (10): (E)p_S and the intrinsic x-y-z Euler angles of S
// relative to E minimise the normalised gyroscope and accelerometer residuals between the
// measured IMU signals and the ones modelled from the encoders with eqs. (8)-(9)
// (reflex/core/imu_model.h). Optional beyond the paper: gyro and accel bias, IMU time offset.
//
// The robot is planar (omega about z only), so the height (E)p_S,z enters neither (8) nor (9):
// it is not observable from any motion and is held at the robot file's value.
#pragma once

#include <array>
#include <ostream>
#include <string>

#include "reflex/calib/log_data.h"
#include "reflex/calib/signal.h"
#include "reflex/calib/trajectory.h"
#include "reflex/core/model.h"

namespace reflex::calib {

struct ImuCalibOptions {
  TrajectoryOptions trajectory{};
  bool estimate_bias = false;         // gyro and accel bias in S as extra parameters
  bool estimate_time_offset = false;  // IMU delay dt: measured(t) = model(t - dt)
  bool robust = false;                // Huber loss, scale from the initial residuals' MAD
  double trim_s = 0.25;               // [s] dropped at both ends (filter edge effects), >= 0
  double max_time_offset_s = 0.05;    // [s] bound on |dt|, > 0
  double min_duration_s = 2.0;        // [s] shortest usable log after trimming
  // Excitation gates (before solving): without rotation the lever arm is invisible, without
  // in-plane acceleration the rotation about z is.
  double min_omega_radps = 0.1;       // [rad/s] required max |phid|
  double min_alpha_radps2 = 0.5;      // [rad/s^2] required max |phidd|
  double min_accel_mps2 = 0.5;        // [m/s^2] required RMS in-plane platform acceleration
  // Observability gates (after solving): 1-sigma limits of the fitted parameters.
  double max_std_position_m = 2e-3;   // [m]
  double max_std_angle_deg = 0.2;     // [deg]
  int max_iterations = 100;
  int init_alternations = 8;          // closed-form Wahba / linear LS alternations
};

// Per channel: gyro x, y, z then accel x, y, z.
using ChannelQuality = std::array<FitQuality, 6>;

struct ImuCalibResult {
  core::ImuMountingConfig mounting{};       // the fit (position z as given)
  core::ImuMountingConfig initial{};        // closed-form initial guess
  core::Vec3 std_position_m = core::Vec3::Zero();
  core::Vec3 std_euler_deg = core::Vec3::Zero();
  core::Vec3 gyro_bias_radps = core::Vec3::Zero(), std_gyro_bias_radps = core::Vec3::Zero();
  core::Vec3 accel_bias_mps2 = core::Vec3::Zero(), std_accel_bias_mps2 = core::Vec3::Zero();
  double time_offset_s = 0.0, std_time_offset_s = 0.0;
  double a_max_mps2 = 0.0, omega_max_radps = 0.0;  // eq. (10) normalisation, from the data
  ChannelQuality before{}, after{};  // nominal mounting vs fit
  double cost_initial = 0.0, cost_final = 0.0;     // eq. (10) / 2 at the closed-form guess, fit
  int iterations = 0;
  double solve_time_s = 0.0, total_time_s = 0.0;
  std::size_t n_samples = 0;
  double duration_s = 0.0;
};

// log: joints and IMU; nominal: the robot file's mounting (starting point; its z is kept).
// Throws CalibError on bad input. progress (may be null) gets one line per solver iteration.
ImuCalibResult calibrate_imu(const core::Model& model, const LogData& log,
                             const core::ImuMountingConfig& nominal, const ImuCalibOptions& opt,
                             std::ostream* progress);

// Human-readable report of a result.
void print_report(const ImuCalibResult& r, const ImuCalibOptions& opt, std::ostream& os);

// Intrinsic x-y-z Euler angles [rad] of R = Rx(a) Ry(b) Rz(c).
core::Vec3 euler_xyz_from_rotation(const core::Mat3& R);

}  // namespace reflex::calib
