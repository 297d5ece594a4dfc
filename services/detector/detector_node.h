// The detector process's LCM adapter: REFLEX_STATE (+ REFLEX_STATUS) in, REFLEX_CONTACT,
// REFLEX_WRENCH and REFLEX_STATUS out. One wrench_t per state sample (every method, thresholds,
// exceeded flags; answers_seq = the joints seq the state answers; utime = the state's utime).
// Contact events go out before the wrench of the same sample so that the safety service sees
// the class before it answers the sample. No heap allocation per sample: the wrench message and
// its encode buffer are preallocated (contact events, rare, may allocate).
//
// Plausibility: REFLEX_STATE passes a StreamGuard (core/stream_guard.h) on (seq, utime):
// duplicates, old and implausible states are counted and dropped (no wrench), a restart of the
// estimator's stream resets the detector, a second interleaved stream makes the status FAULT
// (until a second of states came without it).
//
// Samples not evaluated (wrenches NaN, no contact event, core/detector.h):
//  - a state whose flags say the estimator rejected a sensor sample (kFlagNonFinite): its
//    measurement is the last good one with the new sample's torques, i.e. no measurement; status
//    FAULT (a sensor fault, never a contact);
//  - upstream_stop_window_s of sample time from a stop the detector did not cause, read from
//    REFLEX_STATUS: the robot side ("bridge") turning FAULT, or STOPPED from a running state while
//    the primary method has no open contact episode (its watchdog, a driver stop, the safety's
//    fault stop), or the safety turning FAULT (a fail-safe stop). The robot side's status is the
//    cleanest source: it reports the stop itself, whoever caused it, and it is causally ahead of
//    the braking samples (published before the joints sample that brakes); a stop following the
//    detector's own detection (the primary episode open) is evaluated as usual. Ends early when
//    the robot side reports OK again (resumed after a reset).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "reflex/contact_t.hpp"
#include "reflex/core/detector.h"
#include "reflex/service/runtime.h"
#include "reflex/state_t.hpp"
#include "reflex/status_t.hpp"
#include "reflex/wrench_t.hpp"

namespace reflex::detector {

class DetectorNode {
 public:
  DetectorNode(lcm::LCM& lcm, const core::Model& model, const core::DetectorConfig& cfg);

  // Handlers (subscribed in the constructor).
  void on_state(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void on_status(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  // Processes one decoded state (also used by tests and benchmarks).
  void process(const reflex::state_t& s);
  // Status publication (call from the poll loop).
  void tick(std::int64_t now_mono_us);

  service::StatusPublisher& status() { return status_; }
  const core::Detector& detector() const { return det_; }
  std::int64_t counter(int idx) const { return status_.counter(idx); }
  int c_samples = 0, c_malformed = 0, c_nonfinite = 0, c_kinematics = 0, c_out_of_order = 0,
      c_seq_gaps = 0, c_events = 0, c_upstream_flags = 0, c_encode_fail = 0, c_duplicates = 0,
      c_implausible = 0, c_restarts = 0, c_second_stream = 0, c_rejected_input = 0,
      c_not_evaluated = 0, c_upstream_stops = 0, c_stops_at_rest = 0;
  // [m/s], [rad/s] below these the platform is at rest: a stop then opens no upstream-stop window
  static constexpr double kRestSpeed_mps = 1e-3, kRestRate_radps = 1e-2;
  // The sample-time end of the current not-evaluated window (INT64_MIN: none).
  std::int64_t upstream_stop_until_us() const { return stop_until_us_; }

 private:
  void publish_wrench(const reflex::state_t& s);
  void publish_event(const reflex::state_t& s, int method);
  void update_state();
  void start_upstream_stop(const std::string& service, const std::string& detail);

  lcm::LCM& lcm_;
  core::Detector det_;
  core::DetectorOutput out_;
  core::DetectorInput in_;
  service::StatusPublisher status_;
  reflex::wrench_t wrench_msg_;
  std::vector<std::uint8_t> buf_;
  std::int64_t wrench_seq_ = 0, contact_seq_ = 0;
  bool have_state_ = false;
  std::int64_t last_state_seq_ = 0;
  std::int8_t estimator_state_ = reflex::status_t::STARTING;
  std::string estimator_detail_;
  core::DetectorStatus last_status_ = core::DetectorStatus::kOk;
  std::int64_t last_bad_seq_ = -1;
  bool last_rejected_input_ = false;  // the last not-evaluated sample was a rejected sensor sample
  core::StreamGuard guard_;
  std::int64_t second_seen_ = 0, rej_shown_ = 0, rej_shown_us_ = 0;
  bool second_stream_ = false;  // FAULT until kSecondClearStates states came without it
  std::int64_t since_second_ = 0;
  static constexpr std::int64_t kSecondClearStates = 1000;
  std::array<char, 512> rej_buf_{};
  // Stops the detector did not cause (see above).
  std::int8_t bridge_state_ = reflex::status_t::STARTING, safety_state_ = reflex::status_t::STARTING;
  bool stop_pending_ = false;  // the window starts at the next state's utime
  std::int64_t stop_until_us_ = INT64_MIN;
  std::string stop_detail_;
  bool primary_in_episode_ = false;
};

}  // namespace reflex::detector
