#include "mujoco_plant.h"

#include <cmath>
#include <stdexcept>

#include "reflex/service/runtime.h"
#include "robot_loop.h"

namespace reflex::ethercat::emu {

std::string bus_drill_problem(const robot::ScenarioConfig& sc) {
  if (!sc.sim.faults.nan_joints_s.empty())
    return sc.file + ": sim.faults.nan_joints_s: a NaN current cannot come over the bus (an int16 per mille); use "
                     "sim.faults.nan_encoders_s (a position glitch) instead";
  return "";
}

MujocoPlant::MujocoPlant(const robot::ScenarioConfig& sc, const core::RobotConfig& robot, const HardwareConfig& hw,
                         lcm::LCM* lcm)
    : sc_(sc), hw_(hw), lcm_(lcm), T_(sc.sample_period_s), clock_(sc.sample_period_s) {
  // The sim backend's sensor models and drills act as on the sim backend, in the board's and the
  // drives' terms: the IMU transport delay (sim.imu.delay_ms) is the board's (the sample in frame k
  // was measured delay earlier; the bridge must be told the same, imu.delay_ms of the hardware
  // config), an IMU burst drop leaves the board's counter and values as they were, a NaN IMU goes
  // out as float NaN, a NaN encoder as a position glitch (slaves.cpp). A NaN joint torque has no
  // meaning on the bus (the drive's current is an integer): refused.
  if (const std::string why = bus_drill_problem(sc); !why.empty()) throw std::runtime_error(why);
  if (std::abs(T_ - hw.cycle_time_s) > 1e-9)
    throw std::runtime_error(sc.file + ": sample_period_s " + std::to_string(T_) + " s differs from bus.cycle_time_ms of " +
                             hw.file);
  // The same start pose and model as the bridge's loop (robot_loop.cpp).
  const core::RobotConfig model_cfg = bridge::simulated_model_config(robot);
  const core::Model model(model_cfg);
  const Vec3 x0 = robot::make_trajectory(sc, model)->start();
  sim_ = std::make_unique<bridge::SimBackend>(sc, robot);
  robot::BackendStart bs;
  bs.sample_period_s = T_;
  bs.x0_E = x0;
  sim_->start(bs);
  // Before the world starts the encoders read the assembled pose, at rest.
  core::Vec9 q9;
  if (model.inverse_kinematics(x0, q9) != core::IkStatus::kOk)
    throw std::runtime_error(sc.file + ": the start pose is not reachable");
  for (int i = 0; i < 3; ++i) out_.q_rad[i] = q9[3 * i];
  truth_.bodies.reserve(16);
}

void MujocoPlant::set_imu(const Vec3& f, const Vec3& w) {
  // The board's raw entries: the inverse of the master's scale_imu (platform axis i = sign *
  // sensor axis |axis[i]|, sensor units).
  for (int i = 0; i < 3; ++i) {
    const int a = hw_.imu.acc_axis[i], g = hw_.imu.gyro_axis[i];
    out_.acc_mps2[std::abs(a) - 1] = (a > 0 ? 1.0 : -1.0) * f[i] / hw_.imu.acc_scale_mps2;
    out_.gyro_radps[std::abs(g) - 1] = (g > 0 ? 1.0 : -1.0) * w[i] / hw_.imu.gyro_scale_radps;
  }
}

void MujocoPlant::step(double, const PlantInput& in) {
  if (!started_) {
    // Sample 0 is the first frame after the one that found every drive enabled.
    if (!armed_) {
      ++out_.imu_samples;  // at rest before the world starts, one sample per frame
      armed_ = in.enabled[0] && in.enabled[1] && in.enabled[2];
      return;
    }
    started_ = true;
    std::fprintf(stderr, "[emu] world: sample 0 (the drives are enabled)\n");
  }
  const std::int64_t k = k_;
  const Vec3 tau(in.enabled[0] ? in.tau_Nm[0] : 0.0, in.enabled[1] ? in.tau_Nm[1] : 0.0,
                 in.enabled[2] ? in.tau_Nm[2] : 0.0);
  sim_->apply_torques(k, tau);
  sim_->measure(k, meas_);
  for (int i = 0; i < 3; ++i) {
    out_.q_rad[i] = meas_.q_a_rad[i];
    out_.tau_Nm[i] = meas_.tau_m_Nm[i];
  }
  if (meas_.imu) {
    set_imu(meas_.f_S_mps2, meas_.omega_S_radps);
    ++out_.imu_samples;
  }
  if (lcm_) {
    sim_->truth(k, truth_);
    truth_.utime = clock_.utime(k);
    truth_.seq = k;
    truth_.publish_mono_us = service::mono_us();
    service::publish_encoded(*lcm_, service::channel::kTruth, truth_, buf_);
  }
  sim_->finish_sample(k);
  ++k_;
}

}  // namespace reflex::ethercat::emu
