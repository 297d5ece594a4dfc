// The bridge process loop: MuJoCo bench + controller + sensor models, publishing REFLEX_IMU,
// REFLEX_JOINTS, REFLEX_TRUTH and REFLEX_STATUS per 1 ms sample and obeying REFLEX_SAFETY, in
// lockstep (step only after sample k is answered) or realtime (1 kHz, CLOCK_MONOTONIC).
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <array>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "motion.h"
#include "reflex/core/controller.h"
#include "reflex/core/model.h"
#include "reflex/core/sensor_model.h"
#include "reflex/imu_t.hpp"
#include "reflex/joints_t.hpp"
#include "reflex/service/latency_histogram.h"
#include "reflex/safety_cmd_t.hpp"
#include "reflex/service/runtime.h"
#include "reflex/truth_t.hpp"
#include "scenario.h"
#include "sim.h"

namespace reflex::bridge {

struct BridgeOptions {
  ScenarioConfig scenario;
  core::RobotConfig robot;  // the true robot the bridge simulates
  bool lockstep = true;
  double max_runtime_s = 0.0;  // [s] wall; 0: none
  std::string program = "reflex-bridge";
};

// The true robot with its minimal inertial parameters derived from its physical masses
// (what the MJCF simulates), for the controller and the model-consistency check.
core::RobotConfig simulated_model_config(const core::RobotConfig& robot);

// Builds the trajectory a scenario asks for (start pose = its first point). Throws
// std::runtime_error with a clear message if it leaves the task space or nears a singularity.
std::unique_ptr<core::Trajectory> make_trajectory(const ScenarioConfig& sc, const core::Model& model);

// True contact wrench in platform coordinates, eq. (2), from the sample's contacts (ws: scratch).
Vec3 contact_wrench_x(const core::Model& model, const SampleTruth& truth, core::Workspace& ws);

class Bridge {
 public:
  // Start-up: builds the model, trajectory (refused if outside limits) and the MuJoCo bench.
  // Throws std::runtime_error / config::ConfigError.
  Bridge(const BridgeOptions& opt, lcm::LCM& lcm);
  // Runs to duration_s of sample time. 0: done; 1: lockstep answer timeout (message on stderr).
  int run();

 private:
  struct ImuSample {
    std::int64_t k = 0;
    Vec3 f = Vec3::Zero(), w = Vec3::Zero();
  };
  void on_safety(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void sample(std::int64_t k);
  void publish_truth(std::int64_t k, const SampleTruth& tr);
  const char* validate(const reflex::safety_cmd_t& c) const;
  void set_state(std::int8_t st, const std::string& detail);
  bool imu_dropped(std::int64_t k) const;

  BridgeOptions opt_;
  lcm::LCM& lcm_;
  core::Model model_;
  std::unique_ptr<core::Trajectory> traj_;
  core::Controller ctrl_;
  std::unique_ptr<Sim> sim_;
  std::unique_ptr<Motion> motion_;
  core::EncoderModel enc_;
  core::TorqueSensorModel torque_;
  core::ImuNoiseModel imu_;
  core::DelayLine<ImuSample, 64> imu_delay_;
  // Fault drill: IMU samples k in [first, second) are measured but not published (sim.faults).
  std::vector<std::pair<std::int64_t, std::int64_t>> imu_drops_;
  std::vector<std::int64_t> nan_imu_k_, nan_joints_k_, nan_encoders_k_;  // fault drill: samples published as NaN
  service::StatusPublisher status_;
  core::Workspace ws_, ws_truth_;
  core::TrajectorySample ref_;
  SampleTruth truth_;
  reflex::joints_t joints_msg_;
  reflex::imu_t imu_msg_;
  reflex::truth_t truth_msg_;
  std::vector<std::uint8_t> pub_buf_ = std::vector<std::uint8_t>(4096);  // encode buffer (publish_encoded)
  Vec3 q_prev_ = Vec3::Zero();

  std::int64_t k_ = 0;                 // current sample
  bool answered_ = false;              // lockstep: answer to sample k_ arrived
  double last_valid_cmd_t_ = 0.0;      // [s] sample time of the newest valid command
  std::int64_t last_answered_seq_ = -1;
  bool watchdog_tripped_ = false;
  int c_samples_, c_cmds_, c_malformed_, c_bad_, c_late_, c_latched_early_, c_missing_, c_watchdog_, c_saturated_,
      c_contact_samples_, c_imu_dropped_;
  // Round trip as the robot sees it: joints_t publish of sample k -> the answer to k handled here.
  static constexpr std::size_t kPubRing = 256;
  std::array<std::int64_t, kPubRing> joints_pub_mono_us_{};  // by seq % kPubRing
  std::array<std::int64_t, kPubRing> joints_pub_seq_{};
  service::LatencyHistogram answer_rtt_{5, 20000};
  int c_rtt_n_, c_rtt_p50_, c_rtt_p99_, c_rtt_max_, c_rtt_1ms_;
  void update_rtt_counters();
  bool answered_k() const { return answered_ || last_answered_seq_ >= k_; }
};

}  // namespace reflex::bridge
