// The emulated bus's plant as the MuJoCo bench: the sim backend's own simulation and sensor
// models (bridge::SimBackend: Sim, encoders, torque sensing, IMU noise, all seeded from the
// scenario) behind the emulator's Plant interface. The emulator is the simulated world, not the
// robot: it also publishes the world's ground truth on REFLEX_TRUTH (signed as the bridge, whose
// channel that is), which the analysis needs for detection delays and peak forces. This is for
// evaluation in simulation only; a real robot has no REFLEX_TRUTH.
//
// Timing (one world sample per process-data frame, the frame's torques acting over it):
//   - the world waits at the scenario's start pose, at rest, until every drive is in operation
//     enabled; the first frame after that is sample 0 (the bridge's sample 0: its backend starts
//     the loop as soon as it sees the drives enabled);
//   - frame k: the drives' torques of the frame -> SimBackend sample k (truth at t_k, the IMU
//     window around t_k), then the frame is answered with sample k's encoders, measured torques
//     and IMU, as the sim backend publishes them; the emulator steps before it answers
//     (Bus::between), so the bus adds no delay of its own;
//   - a frame the emulator drops or never sees (link down) does not advance the world.
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "plant.h"
#include "reflex/ethercat/hardware_config.h"
#include "reflex/truth_t.hpp"
#include "sample_clock.h"
#include "scenario.h"
#include "sim_backend.h"

namespace reflex::ethercat::emu {

using core::Vec3;

// "" if the scenario's sensor drills can run over the bus, else why not (file, key, what instead).
std::string bus_drill_problem(const robot::ScenarioConfig& sc);

class MujocoPlant : public Plant {
 public:
  // robot: the true robot (the scenario's robot file); hw: for the IMU's units and axes (the
  // plant answers in the board's units); lcm: where REFLEX_TRUTH goes (nullptr: nowhere).
  // Throws std::runtime_error if the scenario needs what the emulator does not model.
  MujocoPlant(const robot::ScenarioConfig& sc, const core::RobotConfig& robot, const HardwareConfig& hw,
              lcm::LCM* lcm);
  void step(double dt_s, const PlantInput& in) override;
  PlantOutput output() const override { return out_; }

  bool started() const { return started_; }
  // The world's sample: the next one to be stepped (-1 before the world started).
  std::int64_t sample() const { return started_ ? k_ : -1; }
  double duration_s() const { return sc_.duration_s; }

 private:
  robot::ScenarioConfig sc_;
  HardwareConfig hw_;
  lcm::LCM* lcm_;
  std::unique_ptr<bridge::SimBackend> sim_;
  robot::Measurements meas_;
  reflex::truth_t truth_;
  std::vector<std::uint8_t> buf_ = std::vector<std::uint8_t>(4096);
  PlantOutput out_;
  double T_ = 1e-3;
  robot::SampleClock clock_;
  bool started_ = false, armed_ = false;
  std::int64_t k_ = 0;
  void set_imu(const Vec3& f_S, const Vec3& w_S);
};

}  // namespace reflex::ethercat::emu
