// Synthetic LCM logs for the calibration tests: a smooth multi-sine platform trajectory, joint
// signals by the core model's inverse kinematics and differential kinematics, IMU signals by the
// core IMU model (eqs. 8-9), motor torques by the operational-space dynamics (eq. 1, F_ext = 0).
// Optional sensor effects with the bench's specs (docs/testbench.md): encoder noise and quantisation,
// IMU white noise at 1 kHz, IMU bias and delay, torque noise.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include <lcm/lcm-cpp.hpp>

#include "reflex/core/imu_model.h"
#include "reflex/core/model.h"
#include "reflex/imu_t.hpp"
#include "reflex/joints_t.hpp"
#include "reflex/truth_t.hpp"

namespace reflex::calib::test {

using core::Vec3;

struct SynthOptions {
  double duration_s = 20.0;
  double rate_hz = 1000.0;
  double motion_scale = 1.0;  // scales all amplitudes (0: robot at rest at home)
  double phi_scale = 1.0;     // scales the rotation amplitudes only (0: pure translation)
  double freq_scale = 1.0;    // scales all frequencies (excitation for identification)
  bool noise = false;
  double encoder_noise_rad = 4e-4 * core::kDegToRad;
  double encoder_res_rad = 1.2e-5 * core::kDegToRad;
  double accel_sigma = 180e-6 * 9.80665 * std::sqrt(500.0);   // density * sqrt(fs/2)
  double gyro_sigma = 0.007 * core::kDegToRad * std::sqrt(500.0);
  double torque_sigma = 0.02;  // [Nm]
  Vec3 gyro_bias = Vec3::Zero(), accel_bias = Vec3::Zero();
  double imu_delay_s = 0.0;  // IMU sample at t measures the state at t - delay
  double torque_lead_s = 0.0;  // logged tau at t is the torque of t + lead (a held command)
  bool write_joints = true, write_imu = true, write_truth = true;
  unsigned seed = 1;
};

// Multi-sine pose inside the task space (|(x, y)| <= 0.17 m, |phi| <= 16 deg), with analytic
// derivatives. Frequencies are incommensurate so that all joints move in both directions.
inline void pose(double t, const SynthOptions& o, Vec3& x, Vec3& xd, Vec3& xdd) {
  struct Term { int axis; double amp, f_hz, ph; };
  static const Term terms[] = {{0, 0.10, 0.50, 0.0}, {0, 0.04, 1.30, 0.7}, {1, 0.10, 0.40, 1.0},
                               {1, 0.035, 1.10, 2.1}, {2, 0.20, 0.60, 0.3}, {2, 0.08, 1.70, 1.4}};
  x.setZero();
  xd.setZero();
  xdd.setZero();
  for (const Term& tm : terms) {
    const double a = tm.amp * o.motion_scale * (tm.axis == 2 ? o.phi_scale : 1.0);
    const double w = 2.0 * M_PI * tm.f_hz * o.freq_scale;
    x[tm.axis] += a * std::sin(w * t + tm.ph);
    xd[tm.axis] += a * w * std::cos(w * t + tm.ph);
    xdd[tm.axis] += -a * w * w * std::sin(w * t + tm.ph);
  }
}

struct SynthTruth {
  std::vector<Vec3> x, xd, xdd, tau;
};

// Writes the log; `robot` is the true robot (mounting, dynamics). Returns the true trajectory.
inline SynthTruth write_synthetic_log(const std::string& path, const core::RobotConfig& robot,
                                      const SynthOptions& o) {
  const core::Model model(robot);
  lcm::LogFile log(path, "w");
  if (!log.good()) throw std::runtime_error("cannot write " + path);
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> N01(0.0, 1.0);
  const int n = static_cast<int>(std::lround(o.duration_s * o.rate_hz));
  const double h = 1.0 / o.rate_hz;
  core::Workspace ws;
  core::Vec9 q;
  SynthTruth tr;
  Vec3 q_prev = Vec3::Zero();
  std::vector<std::uint8_t> buf;
  auto put = [&](const char* ch, std::int64_t utime, const auto& msg) {
    buf.resize(msg.getEncodedSize());
    msg.encode(buf.data(), 0, static_cast<int>(buf.size()));
    lcm::LogEvent ev;
    ev.eventnum = 0;
    ev.timestamp = utime;
    ev.channel = ch;
    ev.datalen = static_cast<std::int32_t>(buf.size());
    ev.data = buf.data();
    log.writeEvent(&ev);
  };
  const Vec3 home = robot.home_x;
  for (int k = 0; k < n; ++k) {
    const double t = k * h;
    const std::int64_t utime = 1000000 + static_cast<std::int64_t>(std::llround(t * 1e6));
    Vec3 x, xd, xdd;
    pose(t, o, x, xd, xdd);
    x += home;
    if (model.inverse_kinematics(x, q) != core::IkStatus::kOk)
      throw std::runtime_error("synthetic pose unreachable");
    model.kinematics(x, xd, ws);
    model.dynamics(ws);
    const Vec3 F = ws.M_x * xdd + ws.c_x + ws.g_x + ws.F_fr_x;  // eq. (1), F_ext = 0
    const Vec3 tau = model.motor_torque(ws, F);
    tr.x.push_back(x);
    tr.xd.push_back(xd);
    tr.xdd.push_back(xdd);
    tr.tau.push_back(tau);
    Vec3 q_a(q[0], q[3], q[6]);
    Vec3 qd_a = ws.J_qa_x * xd;
    Vec3 tau_m = tau;
    if (o.torque_lead_s != 0.0) {
      Vec3 xl, xdl, xddl;
      pose(t + o.torque_lead_s, o, xl, xdl, xddl);
      xl += home;
      core::Workspace wl;
      model.kinematics(xl, xdl, wl);
      model.dynamics(wl);
      tau_m = model.motor_torque(wl, wl.M_x * xddl + wl.c_x + wl.g_x + wl.F_fr_x);
    }
    if (o.noise) {
      for (int j = 0; j < 3; ++j) {
        q_a[j] += o.encoder_noise_rad * N01(rng);
        q_a[j] = std::round(q_a[j] / o.encoder_res_rad) * o.encoder_res_rad;
        tau_m[j] += o.torque_sigma * N01(rng);
      }
      qd_a = k == 0 ? qd_a : Vec3((q_a - q_prev) / h);  // encoder differences
    }
    q_prev = q_a;
    if (o.write_joints) {
      reflex::joints_t m{};
      m.utime = utime;
      m.seq = k;
      for (int j = 0; j < 3; ++j) {
        m.q_a_rad[j] = q_a[j];
        m.qd_a_radps[j] = qd_a[j];
        m.tau_m_Nm[j] = tau_m[j];
      }
      put("REFLEX_JOINTS", utime, m);
    }
    if (o.write_imu) {
      Vec3 xi = x, xdi = xd, xddi = xdd;
      if (o.imu_delay_s != 0.0) {
        pose(t - o.imu_delay_s, o, xi, xdi, xddi);
        xi += home;
      }
      Vec3 w, f;
      const Vec3 e = robot.imu.euler_xyz_deg * core::kDegToRad;
      core::imu_output<double>(xi, xdi, xddi, robot.imu.position_m, e, robot.dynamics.gravity_mps2,
                               w, f);
      w += o.gyro_bias;
      f += o.accel_bias;
      if (o.noise)
        for (int j = 0; j < 3; ++j) {
          w[j] += o.gyro_sigma * N01(rng);
          f[j] += o.accel_sigma * N01(rng);
        }
      reflex::imu_t m{};
      m.utime = utime;
      m.seq = k;
      for (int j = 0; j < 3; ++j) {
        m.f_S_mps2[j] = f[j];
        m.omega_S_radps[j] = w[j];
      }
      put("REFLEX_IMU", utime, m);
    }
    if (o.write_truth) {
      reflex::truth_t m{};
      m.utime = utime;
      m.seq = k;
      for (int j = 0; j < 3; ++j) {
        m.x_E[j] = x[j];
        m.xd_E[j] = xd[j];
        m.xdd_E[j] = xdd[j];
        m.q_a_rad[j] = q[3 * j];
        m.tau_m_Nm[j] = tau[j];
      }
      m.n_bodies = 0;
      put("REFLEX_TRUTH", utime, m);
    }
  }
  return tr;
}

// The bench with a given true IMU mounting.
inline core::RobotConfig robot_with_imu(const Vec3& p_mm, const Vec3& euler_deg) {
  core::RobotConfig r = core::RobotConfig::imes_bench();
  r.imu.position_m = p_mm * 1e-3;
  r.imu.euler_xyz_deg = euler_deg;
  return r;
}

inline std::string tmp_path(const std::string& name) {
  return "/tmp/reflex_calib_test_" + std::to_string(::getpid()) + "_" + name;
}

}  // namespace reflex::calib::test
