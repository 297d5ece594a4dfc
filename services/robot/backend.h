// The robot-side driver interface: what the sample loop (robot_loop.h) needs from a robot, real
// or simulated. docs/hardware.md states the contract a backend must meet.
//
// One sample k, in this order, from the loop's thread only:
//   platform_state(k)   the pose / velocity at t_k the controller tracks from
//   apply_torques(k)    the motor torques for sample k (held until the next apply)
//   measure(k)          what sample k publishes: joints, an IMU sample if one is due
//   truth(k)            only when has_truth(): the simulator's ground truth (REFLEX_TRUTH)
//   ... the loop publishes and waits for (lockstep) or polls (realtime) the safety's answer ...
//   finish_sample(k)    the rest of sample k (sim: the remaining substeps)
// status() is read once per sample after finish_sample; quick_stop() when the loop stops hard.
// No allocation and no blocking beyond the cycle in any per-sample call.
#pragma once

#include <cstdint>

#include "reflex/core/robot_config.h"
#include "reflex/truth_t.hpp"

namespace reflex::robot {

using core::Vec3;

struct BackendStart {
  double sample_period_s = 0.0;  // [s] T, the loop's (sample_clock.h)
  Vec3 x0_E = Vec3::Zero();      // [m, m, rad] the trajectory's start pose: the robot must be at rest there
};

// Sample k's measurements, as they go out on REFLEX_JOINTS / REFLEX_IMU (seq = k, utime = k T).
struct Measurements {
  Vec3 q_a_rad = Vec3::Zero();     // [rad] active joint angles at t_k (motor encoders, model.h convention)
  Vec3 qd_a_radps = Vec3::Zero();  // [rad/s] their rates
  Vec3 tau_m_Nm = Vec3::Zero();    // [Nm] the motor torques acting over sample k, as the drives measure them
  bool imu = false;                // an IMU sample goes out with this sample
  std::int64_t imu_k = 0;          // the sample it belongs to (<= k: a delayed IMU is older)
  Vec3 f_S_mps2 = Vec3::Zero();    // [m/s^2] specific force, sensor frame S
  Vec3 omega_S_radps = Vec3::Zero();  // [rad/s] angular rate, S
  bool imu_lost = false;           // an IMU sample was due but is not delivered (status imu_dropped)
  bool in_contact = false;         // ground truth only (sim): the robot touches the obstacle
};

struct BackendStatus {
  bool fault = false;      // the robot cannot follow torques any more (drive fault, lost bus, ...)
  const char* reason = "";  // static or backend-owned text naming the cause, for REFLEX_STATUS
};

class Backend {
 public:
  virtual ~Backend() = default;
  // "sim", "ethercat", ...: for messages.
  virtual const char* name() const = 0;
  // Start-up, once, before sample 0 (may allocate, may take seconds). Throws std::runtime_error
  // naming what is missing or wrong; the process then exits 2.
  virtual void start(const BackendStart& s) = 0;
  // The platform pose x_E [m, m, rad] and velocity at t_k for the controller (sim: the simulated
  // state; hardware: forward kinematics of the encoders read for sample k).
  virtual void platform_state(std::int64_t k, Vec3& x_E, Vec3& xd_E) = 0;
  // The motor torques of sample k [Nm] (already limited by the controller).
  virtual void apply_torques(std::int64_t k, const Vec3& tau_m_Nm) = 0;
  // Sample k's measurements (after apply_torques of k).
  virtual void measure(std::int64_t k, Measurements& m) = 0;
  // True if truth() gives ground truth (a simulator). A hardware backend has none: no REFLEX_TRUTH.
  virtual bool has_truth() const { return false; }
  // Fills the physical fields of sample k's truth_t (the loop sets utime, seq, publish_mono_us).
  virtual void truth(std::int64_t k, reflex::truth_t& m) {}
  // The rest of sample k, after the loop handled the answer (lockstep) or its poll (realtime).
  virtual void finish_sample(std::int64_t k) = 0;
  // Read once per sample; a fault latches the loop (status FAULT, brake, quick_stop).
  virtual BackendStatus status() const = 0;
  // The loop stops hard (watchdog, rejected command, backend fault): a hardware backend triggers
  // the drives' own quick stop here; the loop keeps commanding the braking reference. Sim: nothing
  // to do (the braking reference is the stop).
  virtual void quick_stop(const char* reason) {}
};

}  // namespace reflex::robot
