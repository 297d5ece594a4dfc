// The estimator service's LCM side: REFLEX_JOINTS + REFLEX_IMU in, REFLEX_STATE (one per joint
// sample) and REFLEX_STATUS out, around reflex::core::Estimator. The process (main.cpp) only
// parses flags and config and runs the poll loop; tests drive this class over memq://.
// Both inputs pass a StreamGuard first (core/stream_guard.h): duplicates, old and implausible
// samples are counted and dropped (no state is published for them, the filter never sees them),
// a restart of the joints stream re-initialises the estimator, and a second interleaved stream
// makes the status FAULT, naming it (two producers of the robot's measurements cannot be told
// apart; the safety stops). The status detail names what was rejected.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "estimator_yaml.h"
#include "reflex/core/estimator.h"
#include "reflex/core/stream_guard.h"
#include "reflex/imu_t.hpp"
#include "reflex/joints_t.hpp"
#include "reflex/service/runtime.h"
#include "reflex/state_t.hpp"

namespace reflex::estimator {

class EstimatorNode {
 public:
  EstimatorNode(lcm::LCM& lcm, const core::RobotConfig& robot, const ServiceConfig& cfg);
  EstimatorNode(const EstimatorNode&) = delete;
  EstimatorNode& operator=(const EstimatorNode&) = delete;

  // Freshness check and status publishing; call from the poll loop (every few ms) with the
  // monotonic clock.
  void tick(std::int64_t now_mono_us);

  const core::Estimator& estimator() const { return est_; }
  std::int64_t published() const { return published_; }
  std::int64_t malformed() const { return malformed_; }
  service::StatusPublisher& status() { return status_; }

 private:
  void on_joints(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void on_imu(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void update_counters();
  // The guard's verdict on a sample of its stream; a second stream newly seen by either guard is
  // noted at now_us (< 0: the clock is read then).
  core::StreamVerdict check_stream(core::StreamGuard& guard, std::int64_t seq, std::int64_t utime,
                                   std::int64_t now_us);
  // Whether a sample with verdict v goes on to the core: it passed the guard, or it is non-finite
  // within the window (a sensor delivering NaN is faulty wherever its sample sits in the stream;
  // the core rejects it, counts it and flags the state).
  static bool to_core(core::StreamVerdict v, bool finite);
  void set_state(std::int8_t state, const char* detail);
  // State with a detail naming the rejected input (refreshed at most every status period).
  void set_state_rejections(std::int8_t state, const char* prefix, std::int64_t now);
  std::int64_t rejected_total() const { return joints_guard_.rejected() + imu_guard_.rejected(); }

  lcm::LCM& lcm_;
  ServiceConfig cfg_;
  core::Estimator est_;
  service::StatusPublisher status_;
  reflex::joints_t joints_{};
  reflex::imu_t imu_{};
  reflex::state_t state_{};
  core::StateEstimate out_{};
  std::vector<std::uint8_t> buf_;  // encode buffer, sized once

  std::int64_t seq_ = 0;
  std::int64_t published_ = 0;
  std::int64_t malformed_ = 0;
  std::int64_t input_stale_ = 0;
  std::int64_t last_joints_mono_us_ = -1;
  bool last_sample_stale_ = false;
  bool last_sample_bad_ = false;
  // Non-finite samples (IMU or joints) seen up to the previous tick: a sensor delivering NaN/Inf
  // is faulty, so a new one makes the status FAULT (the safety service stops on it).
  std::int64_t nonfinite_seen_ = 0;
  std::int8_t state_code_ = reflex::status_t::STARTING;
  const char* detail_ = "waiting for joint samples";  // nullptr: the formatted text_
  core::StreamGuard joints_guard_, imu_guard_;
  std::int64_t second_seen_ = 0, last_second_mono_us_ = -1;
  std::int64_t rej_shown_ = -1, rej_shown_us_ = 0, restarts_shown_ = 0;
  std::array<char, 512> rej_buf_{};
  std::string text_;
  int c_samples_, c_imu_, c_imu_fused_, c_gaps_, c_nonfinite_, c_stale_, c_malformed_,
      c_unpaired_, c_fk_, c_rejected_, c_reinit_, c_refilter_, c_published_, c_input_stale_,
      c_imu_gaps_, c_imu_gap_events_, c_imu_gap_max_;
  // Stream plausibility (joints, IMU): duplicates, out of order, implausible, restarts, second stream.
  std::array<int, 5> c_jg_{}, c_ig_{};
};

}  // namespace reflex::estimator
