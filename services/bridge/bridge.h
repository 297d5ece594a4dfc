// The simulated robot as a process loop: robot::RobotLoop (services/robot: controller, reaction
// executor, answers, watchdog, status, the lockstep / realtime cycle) driving SimBackend (MuJoCo
// bench + sensor models + fault drills + truth). Publishes REFLEX_IMU, REFLEX_JOINTS, REFLEX_TRUTH
// and REFLEX_STATUS per sample and obeys REFLEX_SAFETY, in lockstep (step only after sample k is
// answered) or realtime (one sample per sample_period_s, CLOCK_MONOTONIC).
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <memory>
#include <string>

#include "motion.h"
#include "reflex/core/model.h"
#include "robot_loop.h"
#include "scenario.h"
#include "sim.h"
#include "sim_backend.h"

namespace reflex::bridge {

struct BridgeOptions {
  ScenarioConfig scenario;
  core::RobotConfig robot;  // the true robot the bridge simulates
  bool lockstep = true;
  double max_runtime_s = 0.0;  // [s] wall; 0: none
  std::string program = "reflex-bridge";
};

// As reflex-bridge takes them (and reflex-inproc): the scenario file with the --set overrides, and
// the true robot from --robot, else the scenario's `robot`, else config/robots/imes_bench_sim.yaml
// (relative paths as service::resolve_path finds them). Throws config::ConfigError.
BridgeOptions options_from_flags(const std::string& scenario_flag, const std::vector<std::string>& sets,
                                 const std::string& robot_flag, const std::string& source_dir);
// The robot loop's options for `opt` (what Bridge runs; the EtherCAT backend's loop too).
robot::LoopOptions loop_options(const BridgeOptions& opt);

// (make_trajectory: robot_loop.h; simulated_model_config, contact_wrench_x: sim_backend.h; all
// reachable as reflex::bridge::...)

class Bridge {
 public:
  // Start-up: builds the model, trajectory (refused if outside limits) and the MuJoCo bench.
  // Throws std::runtime_error / config::ConfigError.
  Bridge(const BridgeOptions& opt, lcm::LCM& lcm);
  // Runs to duration_s of sample time. 0: done; 1: lockstep answer timeout (message on stderr).
  int run();
  // The parts, for in-process users and tests.
  const robot::RobotLoop& loop() const { return *loop_; }
  const SimBackend& backend() const { return *backend_; }

 private:
  std::unique_ptr<SimBackend> backend_;
  std::unique_ptr<robot::RobotLoop> loop_;
};

}  // namespace reflex::bridge
