// Synthetic robot and sensors for the estimator tests: an analytic rectangle-like trajectory
// (paper IV-C: 1.41 m/s, 12.44 m/s^2), the bench's encoder and IMU specs (docs/testbench.md), and the
// figures of merit (NRMSE = RMSE / range(true), SNR = 10 log10(sum y^2 / sum (y - yhat)^2)).
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include "reflex/core/estimator.h"
#include "reflex/core/imu_model.h"

namespace synth {

using reflex::core::Vec3;
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

struct TrueSample {
  double t_s;
  Vec3 x, xd, xdd;
};

// Rectangle through corners (+-h, +-h) traversed edge by edge with a cycloidal profile
// s = L (tau/D - sin(2 pi tau/D)/(2 pi)): v_max = 2L/D, a_max = 2 pi L/D^2. With L = 0.25 m and
// D = 0.356 s: 1.40 m/s, 12.4 m/s^2. A slow phi oscillation exercises the rotational terms.
// rest_s of standstill first.
struct Rectangle {
  double half_m = 0.125;
  double edge_time_s = 0.356;
  double rest_s = 0.2;
  double phi_amp_rad = 0.1;
  double phi_period_s = 1.424;
  TrueSample at(double t) const {
    TrueSample s{t, Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
    const double c[5][2] = {{-half_m, -half_m}, {half_m, -half_m}, {half_m, half_m},
                            {-half_m, half_m}, {-half_m, -half_m}};
    double tm = t - rest_s;
    int edge = 0;
    double tau = 0.0;
    if (tm > 0) {
      const double cyc = std::fmod(tm, 4.0 * edge_time_s);
      edge = static_cast<int>(cyc / edge_time_s);
      if (edge > 3) edge = 3;
      tau = cyc - edge * edge_time_s;
    }
    const double D = edge_time_s, w = 2.0 * kPi / D;
    const double u = tau / D - std::sin(w * tau) / (2.0 * kPi);     // 0..1
    const double ud = (1.0 - std::cos(w * tau)) / D;
    const double udd = w * std::sin(w * tau) / D;
    for (int k = 0; k < 2; ++k) {
      const double L = c[edge + 1][k] - c[edge][k];
      s.x[k] = c[edge][k] + L * u;
      s.xd[k] = L * ud;
      s.xdd[k] = L * udd;
    }
    const double tp = std::max(0.0, tm), wp = 2.0 * kPi / phi_period_s;
    s.x[2] = phi_amp_rad * std::sin(wp * tp);
    s.xd[2] = tm > 0 ? phi_amp_rad * wp * std::cos(wp * tp) : 0.0;
    s.xdd[2] = -phi_amp_rad * wp * wp * std::sin(wp * tp);
    return s;
  }
};

struct SensorSpec {
  double enc_sigma_rad = 4e-4 * kDeg;      // docs/testbench.md
  double enc_res_rad = 1.2e-5 * kDeg;
  double acc_sigma_mps2 = 180e-6 * 9.81 * std::sqrt(500.0);  // density x sqrt(fs/2)
  double acc_res_mps2 = 2.99e-4;
  double gyro_sigma_radps = 0.007 * kDeg * std::sqrt(500.0);
  double gyro_res_radps = 1.91e-3 * kDeg;
  Vec3 acc_bias{Vec3::Zero()};
  Vec3 gyro_bias{Vec3::Zero()};
  int imu_delay_samples = 0;  // IMU for sample k delivered just before joints k + delay
  unsigned seed = 1;
  static SensorSpec spec_bias() {
    SensorSpec s;
    s.acc_bias = Vec3(0.30, -0.35, 0.25);      // within +-0.04 g
    s.gyro_bias = Vec3(0.04, -0.05, 0.03);     // within +-3 deg/s
    return s;
  }
};

inline double quant(double v, double res) { return res * std::round(v / res); }

// Noise-free joint and IMU samples 0..n-1 along the rectangle (joint rates from encoder
// differences), pre-generated for the benchmark and the allocation test.
struct Inputs {
  std::vector<reflex::core::JointSample> js;
  std::vector<reflex::core::ImuSample> im;
};
inline Inputs noise_free_inputs(const reflex::core::RobotConfig& robot, int n) {
  using reflex::core::Vec3;
  Inputs in;
  const reflex::core::Model model(robot);
  reflex::core::Vec9 q;
  Vec3 q_prev = Vec3::Zero();
  const Rectangle traj;
  for (int k = 0; k < n; ++k) {
    const auto ts = traj.at(k * 1e-3);
    model.inverse_kinematics(ts.x, q);
    reflex::core::JointSample j;
    j.utime_us = k * 1000;
    j.seq = k;
    j.q_a_rad = Vec3(q[0], q[3], q[6]);
    j.qd_a_radps = k ? ((j.q_a_rad - q_prev) / 1e-3).eval() : Vec3::Zero().eval();
    q_prev = j.q_a_rad;
    reflex::core::ImuSample i;
    i.utime_us = k * 1000;
    i.seq = k;
    reflex::core::imu_output<double>(ts.x, ts.xd, ts.xdd, robot.imu.position_m,
                                     robot.imu.euler_xyz_deg * kDeg, robot.dynamics.gravity_mps2,
                                     i.omega_S_radps, i.f_S_mps2);
    in.js.push_back(j);
    in.im.push_back(i);
  }
  return in;
}

struct Run {
  std::vector<TrueSample> truth;
  std::vector<reflex::core::StateEstimate> est;
  std::int64_t sample_us = 1000;
};

// Simulates n samples and runs the estimator on them in arrival order.
inline Run simulate(reflex::core::Estimator& est, const reflex::core::RobotConfig& robot,
                    const SensorSpec& spec, double duration_s, const Rectangle& traj = {}) {
  Run run;
  std::mt19937_64 rng(spec.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const reflex::core::Model& model = est.model();
  const int n = static_cast<int>(duration_s * 1000.0);
  std::vector<reflex::core::ImuSample> imu(n);
  Vec3 q_prev = Vec3::Zero();
  reflex::core::Vec9 q;
  const Vec3 euler = robot.imu.euler_xyz_deg * kDeg;
  for (int k = 0; k < n; ++k) {
    const TrueSample ts = traj.at(k * 1e-3);
    run.truth.push_back(ts);
    // IMU
    Vec3 w_S, f_S;
    reflex::core::imu_output<double>(ts.x, ts.xd, ts.xdd, robot.imu.position_m, euler,
                                     robot.dynamics.gravity_mps2, w_S, f_S);
    imu[k].utime_us = k * 1000;
    imu[k].seq = k;
    for (int i = 0; i < 3; ++i) {
      imu[k].f_S_mps2[i] =
          quant(f_S[i] + spec.acc_bias[i] + spec.acc_sigma_mps2 * n01(rng), spec.acc_res_mps2);
      imu[k].omega_S_radps[i] = quant(w_S[i] + spec.gyro_bias[i] + spec.gyro_sigma_radps * n01(rng),
                                      spec.gyro_res_radps);
    }
    // Encoders
    model.inverse_kinematics(ts.x, q);
    reflex::core::JointSample js;
    js.utime_us = k * 1000;
    js.seq = k;
    for (int i = 0; i < 3; ++i)
      js.q_a_rad[i] = quant(q[3 * i] + spec.enc_sigma_rad * n01(rng), spec.enc_res_rad);
    js.qd_a_radps = k == 0 ? Vec3::Zero().eval() : ((js.q_a_rad - q_prev) / 1e-3).eval();
    q_prev = js.q_a_rad;
    const int ki = k - spec.imu_delay_samples;
    if (ki >= 0) est.add_imu(imu[ki]);
    reflex::core::StateEstimate out;
    est.process_joints(js, out);
    run.est.push_back(out);
  }
  return run;
}

struct Figures {
  Vec3 nrmse{Vec3::Zero()};
  Vec3 snr_db{Vec3::Zero()};
};

// EKF (numeric=false) or baseline (numeric=true) acceleration against the truth, from skip on.
inline Figures figures(const Run& run, bool numeric, int skip = 100) {
  Figures f;
  for (int i = 0; i < 3; ++i) {
    double se = 0, sy = 0, lo = 1e300, hi = -1e300;
    int n = 0;
    for (size_t k = skip; k < run.truth.size(); ++k) {
      const double y = run.truth[k].xdd[i];
      const double yh = numeric ? run.est[k].xdd_numeric[i] : run.est[k].xdd_ekf[i];
      se += (y - yh) * (y - yh);
      sy += y * y;
      lo = std::min(lo, y);
      hi = std::max(hi, y);
      ++n;
    }
    f.nrmse[i] = std::sqrt(se / n) / (hi - lo);
    f.snr_db[i] = 10.0 * std::log10(sy / se);
  }
  return f;
}

}  // namespace synth
