// Operational-space reference trajectories for the motion controller: smooth rest-to-rest
// point-to-point moves, closed polygons of such moves (the paper's rectangle, IV-C), and a
// windowed Fourier series for identification. All are set up once (they may allocate) and
// evaluated per sample without allocation. A trajectory is checked against the task space and the
// singularity guards before the start (check_trajectory).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "reflex/core/model.h"

namespace reflex::core {

struct TrajectorySample {
  Vec3 x = Vec3::Zero();    // [m, m, rad]
  Vec3 xd = Vec3::Zero();   // [m/s, m/s, rad/s]
  Vec3 xdd = Vec3::Zero();  // [m/s^2, m/s^2, rad/s^2]
};

// Quintic smooth step on [0, 1] (C2: zero slope and curvature at both ends) and its first and
// second derivatives in u; 0 below, 1 above. The Fourier series' ramp window.
void smoothstep(double u, double& s, double& sd, double& sdd);

struct MotionLimits {
  // Ranges as the scenario reader checks them (YAML max_rate_dps, max_angacc_dps2 in deg).
  double max_speed_mps = 1.0;       // [m/s] translational speed |(xd, yd)|, (0, 10]
  double max_accel_mps2 = 5.0;      // [m/s^2] translational acceleration |(xdd, ydd)|, (0, 1000]
  double max_rate_radps = 2.0;      // [rad/s] |phid|, (0, 3600 deg/s]
  double max_angacc_radps2 = 20.0;  // [rad/s^2] |phidd|, (0, 1e6 deg/s^2]
};

// Rest-to-rest straight move x0 -> x1 with a sin^2 acceleration pulse, cruise, and the mirrored
// deceleration: continuous acceleration, peaks exactly at the limits (or lower if the move is
// too short to reach the speed limit).
class P2PMove {
 public:
  P2PMove() = default;
  P2PMove(const Vec3& x0, const Vec3& x1, const MotionLimits& lim);
  double duration() const { return T_; }
  // t clamped to [0, duration].
  void eval(double t, TrajectorySample& s) const;
  const Vec3& start() const { return x0_; }
  const Vec3& end() const { return x1_; }

 private:
  void profile(double t, double& s, double& sd, double& sdd) const;  // path parameter s in [0, 1]
  Vec3 x0_ = Vec3::Zero(), d_ = Vec3::Zero(), x1_ = Vec3::Zero();
  double A_ = 0, V_ = 0, Ta_ = 0, Tc_ = 0, T_ = 0;  // in path units [1/s^2, 1/s, s, s, s]
};

class Trajectory {
 public:
  virtual ~Trajectory() = default;
  virtual double duration() const = 0;  // [s]; after it the trajectory holds its last point
  virtual void eval(double t, TrajectorySample& s) const = 0;
  Vec3 start() const {
    TrajectorySample s;
    eval(0.0, s);
    return s.x;
  }
};

// Waypoints joined by P2PMoves with an optional dwell at each waypoint; `closed` returns to the
// first waypoint; the whole sequence repeats `laps` times.
class WaypointTrajectory : public Trajectory {
 public:
  WaypointTrajectory(const std::vector<Vec3>& waypoints, const MotionLimits& lim, bool closed,
                     int laps, double dwell_s, double start_dwell_s);
  double duration() const override { return T_; }
  void eval(double t, TrajectorySample& s) const override;

 private:
  struct Piece {
    double t0;
    bool dwell;
    P2PMove move;
    Vec3 x;
  };
  std::vector<Piece> pieces_;
  double T_ = 0;
};

// x_j(t) = c_j + w(t) sum_k (a_jk sin(k w0 t) + b_jk (cos(k w0 t) - 1)), w a C2 window rising
// over ramp_s at the start and falling at the end, so it starts and ends at rest in c.
// Coefficients: either given explicitly (sin_coeffs / cos_coeffs, e.g. an optimised excitation
// from `reflex-calib excitation`; used as they are, check them with check_motion_limits), or
// drawn from `seed` and scaled so that the motion stays within `amplitude` and the
// speed/acceleration limits.
struct FourierConfig {
  Vec3 center{0.0, 0.0, 0.0};            // [m, m, rad]
  Vec3 amplitude{0.15, 0.15, 0.2};       // [m, m, rad] max |x_j - c_j|, >= 0
  double base_frequency_hz = 0.2;        // [Hz] > 0
  int harmonics = 5;                     // 1..20
  double duration_s = 20.0;              // [s] > 2 ramp_s
  double ramp_s = 1.0;                   // [s] window ramp, > 0
  std::uint64_t seed = 1;
  // Explicit coefficients a_k, b_k [m, m, rad] of harmonic k = 1..harmonics; both empty: random
  // from `seed`; else both must have `harmonics` entries (amplitude and seed are then unused).
  std::vector<Vec3> sin_coeffs, cos_coeffs;
};

class FourierTrajectory : public Trajectory {
 public:
  FourierTrajectory(const FourierConfig& cfg, const MotionLimits& lim);
  double duration() const override { return cfg_.duration_s; }
  void eval(double t, TrajectorySample& s) const override;
  // The coefficients in use (explicit, or the scaled random ones) [m, m, rad] per harmonic.
  const std::vector<Vec3>& sin_coeffs() const { return a_; }
  const std::vector<Vec3>& cos_coeffs() const { return b_; }
  const FourierConfig& config() const { return cfg_; }

 private:
  void series(double t, Vec3& g, Vec3& gd, Vec3& gdd) const;
  FourierConfig cfg_;
  std::vector<Vec3> a_, b_;  // per harmonic
};

// Samples the trajectory every dt_s and checks reachability, task-space and singularity limits
// (Model::within_limits). Returns "" if fine, else a message with the time and the reason.
std::string check_trajectory(const Model& model, const Trajectory& traj, double dt_s = 1e-3);
// Samples the trajectory every dt_s against the speed and acceleration limits (translation
// |(xd, yd)|, |(xdd, ydd)|, rotation |phid|, |phidd|). Returns "" if fine, else a message.
std::string check_motion_limits(const Trajectory& traj, const MotionLimits& lim, double dt_s = 1e-3);
// Peak translational speed / acceleration along it (for reports and tests).
void trajectory_peaks(const Trajectory& traj, double dt_s, double& v_max_mps, double& a_max_mps2);

}  // namespace reflex::core
