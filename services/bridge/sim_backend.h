// The simulated bench as a robot::Backend: MuJoCo Sim (sim.h) + the sensor models (encoders,
// motor torque, IMU noise and transport delay) + the fault drills (sim.faults) + ground truth
// (REFLEX_TRUTH with the eq. (2) contact wrench).
#pragma once

#include <memory>
#include <utility>
#include <vector>

#include "backend.h"
#include "reflex/core/model.h"
#include "reflex/core/sensor_model.h"
#include "sample_clock.h"
#include "scenario.h"
#include "sim.h"

namespace reflex::bridge {

// The true robot with its minimal inertial parameters derived from its physical masses
// (what the MJCF simulates), for the controller and the model-consistency check.
core::RobotConfig simulated_model_config(const core::RobotConfig& robot);

// True contact wrench in platform coordinates, eq. (2), from the sample's contacts (ws: scratch).
Vec3 contact_wrench_x(const core::Model& model, const SampleTruth& truth, core::Workspace& ws);

class SimBackend final : public robot::Backend {
 public:
  // robot: the true robot the bench simulates. Sensor noise seeds derive from the scenario's seed;
  // fault-drill times become samples of the scenario's period (load_scenario validated both).
  SimBackend(const robot::ScenarioConfig& sc, const core::RobotConfig& robot);
  const char* name() const override { return "sim"; }
  // Builds the MuJoCo bench assembled at s.x0_E (throws if unreachable or MuJoCo refuses it).
  void start(const robot::BackendStart& s) override;
  void platform_state(std::int64_t k, Vec3& x_E, Vec3& xd_E) override;
  void apply_torques(std::int64_t k, const Vec3& tau_m_Nm) override;
  void measure(std::int64_t k, robot::Measurements& m) override;
  bool has_truth() const override { return true; }
  void truth(std::int64_t k, reflex::truth_t& m) override;
  void finish_sample(std::int64_t k) override;
  robot::BackendStatus status() const override { return {}; }  // a simulated robot never faults

  const Sim& sim() const { return *sim_; }
  const SampleTruth& sample_truth() const { return truth_; }

 private:
  struct ImuSample {
    std::int64_t k = 0;
    Vec3 f = Vec3::Zero(), w = Vec3::Zero();
  };
  bool imu_dropped(std::int64_t k) const;

  robot::ScenarioConfig sc_;
  core::RobotConfig robot_;
  robot::SampleClock clock_;
  core::Model model_;  // the simulated model (simulated_model_config), for the truth's eq. (2) wrench
  std::unique_ptr<Sim> sim_;
  core::EncoderModel enc_;
  core::TorqueSensorModel torque_;
  core::ImuNoiseModel imu_;
  core::DelayLine<ImuSample, 64> imu_delay_;
  // Fault drill: IMU samples k in [first, second) are measured but not published (sim.faults).
  std::vector<std::pair<std::int64_t, std::int64_t>> imu_drops_;
  std::vector<std::int64_t> nan_imu_k_, nan_joints_k_, nan_encoders_k_;  // fault drill: samples published as NaN
  core::Workspace ws_truth_;
  SampleTruth truth_;
  Vec3 q_prev_ = Vec3::Zero();
};

}  // namespace reflex::bridge
