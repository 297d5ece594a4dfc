// The robot side of the pipeline without a simulator: the sample loop that publishes REFLEX_IMU,
// REFLEX_JOINTS (REFLEX_TRUTH when the backend has ground truth) and REFLEX_STATUS per sample and
// obeys REFLEX_SAFETY, in lockstep (sample k+1 only after sample k is answered) or realtime (one
// sample per period on the absolute CLOCK_MONOTONIC, clock_nanosleep). It owns the controller, the
// reaction executor (Motion), the validation of safety commands, the answer bookkeeping, the
// robot-side watchdog and the status counters, and drives a Backend (backend.h): the MuJoCo bench
// (services/bridge) or a real robot. Links no simulator (tests/robot checks).
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "backend.h"
#include "motion.h"
#include "reflex/core/controller.h"
#include "reflex/core/model.h"
#include "reflex/imu_t.hpp"
#include "reflex/joints_t.hpp"
#include "reflex/safety_cmd_t.hpp"
#include "reflex/service/latency_histogram.h"
#include "reflex/service/runtime.h"
#include "reflex/truth_t.hpp"
#include "sample_clock.h"
#include "scenario.h"

namespace reflex::robot {

struct LoopOptions {
  ScenarioConfig scenario;
  core::RobotConfig robot;  // the controller's model of the robot (the sim: the true robot's masses)
  bool lockstep = true;
  double max_runtime_s = 0.0;  // [s] wall; 0: none
  std::string program = "reflex-bridge";
};

// Builds the trajectory a scenario asks for (start pose = its first point), checked on the
// scenario's sample grid. Throws std::runtime_error with a clear message if it leaves the task
// space, nears a singularity or (explicit Fourier coefficients) exceeds the motion limits.
std::unique_ptr<core::Trajectory> make_trajectory(const ScenarioConfig& sc, const core::Model& model);

// Why a safety command must be refused (nullptr: valid): unknown mode, a non-finite value, a
// RETRACT / RELEASE direction that is not a unit vector (|d| outside [0.9, 1.1]) or a distance
// outside [0, reaction.max_distance].
const char* validate_safety_cmd(const reflex::safety_cmd_t& c, const ReactionConfig& rc);

class RobotLoop {
 public:
  // Start-up: the model, the trajectory (refused if outside the limits), controller, executor,
  // counters, the REFLEX_SAFETY subscription, then backend.start(). Throws std::runtime_error /
  // config::ConfigError. The backend and lcm outlive the loop.
  RobotLoop(const LoopOptions& opt, Backend& backend, lcm::LCM& lcm);
  // Runs to duration_s of sample time. 0: done; 1: lockstep answer timeout (message on stderr).
  int run();

  const core::Model& model() const { return model_; }
  const core::Trajectory& trajectory() const { return *traj_; }
  const Motion& motion() const { return *motion_; }
  const SampleClock& clock() const { return clock_; }
  const service::StatusPublisher& status() const { return status_; }
  // The status counter's current value by name (tests, summaries); -1 if there is none.
  std::int64_t counter(const std::string& name) const;

 private:
  void on_safety(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void sample(std::int64_t k);
  void publish_truth(std::int64_t k);
  void stop_hard(MotionMode cause, const std::string& state_detail, std::int8_t state);
  void check_backend(double t_next);
  void set_state(std::int8_t st, const std::string& detail);

  LoopOptions opt_;
  Backend& backend_;
  lcm::LCM& lcm_;
  SampleClock clock_;
  core::Model model_;
  std::unique_ptr<core::Trajectory> traj_;
  core::Controller ctrl_;
  std::unique_ptr<Motion> motion_;
  service::StatusPublisher status_;
  core::Workspace ws_;
  core::TrajectorySample ref_;
  Measurements meas_;
  reflex::joints_t joints_msg_;
  reflex::imu_t imu_msg_;
  reflex::truth_t truth_msg_;
  std::vector<std::uint8_t> pub_buf_ = std::vector<std::uint8_t>(4096);  // encode buffer (publish_encoded)

  std::int64_t k_ = 0;                 // current sample
  bool answered_ = false;              // lockstep: answer to sample k_ arrived
  double last_valid_cmd_t_ = 0.0;      // [s] sample time of the newest valid command
  std::int64_t last_answered_seq_ = -1;
  bool backend_fault_ = false;         // latched until the process ends
  int c_samples_, c_cmds_, c_malformed_, c_bad_, c_late_, c_latched_early_, c_missing_, c_watchdog_, c_saturated_,
      c_contact_samples_, c_imu_dropped_, c_backend_faults_;
  // Round trip as the robot sees it: joints_t publish of sample k -> the answer to k handled here.
  static constexpr std::size_t kPubRing = 256;
  std::array<std::int64_t, kPubRing> joints_pub_mono_us_{};  // by seq % kPubRing
  std::array<std::int64_t, kPubRing> joints_pub_seq_{};
  service::LatencyHistogram answer_rtt_{5, 20000};
  int c_rtt_n_, c_rtt_p50_, c_rtt_p99_, c_rtt_max_, c_rtt_1ms_;
  void update_rtt_counters();
  bool answered_k() const { return answered_ || last_answered_seq_ >= k_; }
};

}  // namespace reflex::robot
