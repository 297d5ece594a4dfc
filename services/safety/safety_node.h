// The safety process's LCM adapter around core::SafetyMachine. Subscribes REFLEX_JOINTS (the
// pending sample k, and the own deadline: answers late or joint samples stopping),
// REFLEX_WRENCH, REFLEX_CONTACT, REFLEX_STATUS, REFLEX_RESET. No REFLEX_STATE: what it needs of
// the state comes with the detector's answer to the same sample (wrench_t.state_flags for the
// sensor-fault stop, contact_t.xd_E for RELEASE, wrench_t.primary and the exceeded flags for the
// primary method's verdict), so it joins no streams of its own. Publishes one
// safety_cmd_t per wrench sample on REFLEX_SAFETY (answers_seq = the joints seq; the bridge's
// lockstep waits on it), a STOP for a pending sample whose wrench does not come in time, and
// REFLEX_STATUS (service "safety": state, reason, counters). Answers due at once (a trip, a
// fault latch, an expired budget) go out from every handler and from tick(). No heap allocation
// per sample.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "reflex/core/safety.h"
#include "reflex/safety_cmd_t.hpp"
#include "reflex/wrench_t.hpp"
#include "reflex/service/runtime.h"

namespace reflex::safety {

class SafetyNode {
 public:
  SafetyNode(lcm::LCM& lcm, const core::SafetyConfig& cfg, bool lockstep);

  void on_joints(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void on_wrench(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void on_contact(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void on_status(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  void on_reset(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  // Deadlines and status; call from the poll loop, at the latest at wake_deadline_us(). Before a
  // wall-time budget trips, the messages already queued are handled (the answer may be among them:
  // a late wake-up of this process is no late answer). woke_late_us: how much later than its
  // timeout allowed the loop's wait returned: beyond kHostPauseUs this top-priority process could
  // not run, and neither could the stages on its CPU (a host pause, SafetyMachine::excuse_pause).
  void tick(std::int64_t now_mono_us, std::int64_t woke_late_us = 0);
  static constexpr std::int64_t kHostPauseUs = 1000;
  // [us, monotonic] the next wall-clock deadline (pending sample, silent joints stream).
  std::int64_t wake_deadline_us() const;

  const core::SafetyMachine& machine() const { return sm_; }
  service::StatusPublisher& status() { return status_; }
  std::int64_t malformed() const { return malformed_; }

 private:
  // A message that does not decode (or names another sender than the one that signed it) is
  // counted and dropped, never used.
  void count_malformed() {
    ++malformed_;
    status_.inc(c_malformed_);
  }
  template <class Msg>
  bool decoded(const lcm::ReceiveBuffer* rbuf, Msg& m) {
    if (service::decode(rbuf, m)) return true;
    count_malformed();
    return false;
  }
  void publish(const core::SafetyCommand& c);
  void answer_due(std::int64_t now_mono_us);  // publishes what check_timeout says is due
  void update_status();
  void update_rejections(std::int64_t now_mono_us);

  lcm::LCM& lcm_;
  core::SafetyMachine sm_;
  service::StatusPublisher status_;
  reflex::safety_cmd_t msg_;
  core::SafetyCommand cmd_;
  core::WrenchInput win_;
  // Wrenches that overtook their joints sample on the way here (UDP keeps no order between
  // senders: seen on a loaded 2-core machine, the detector's answer before the bridge's sample).
  // Held until that sample arrives instead of rejected, which would leave the sample unanswered
  // and stop the robot on the deadline. At most kEarlyAhead samples ahead, kEarlyHeld at once.
  static constexpr int kEarlyAhead = 2, kEarlyHeld = 4;
  std::array<core::WrenchInput, kEarlyHeld> early_{};
  int early_n_ = 0;
  int c_early_ = 0;
  void apply_wrench(const core::WrenchInput& w, std::int64_t now_us);
  std::vector<std::uint8_t> buf_;
  std::int64_t seq_ = 0;
  std::int64_t malformed_ = 0;
  int c_malformed_ = 0;
  std::vector<int> c_;  // status counter slots of kMachineCounters (safety_node.cpp)
  reflex::wrench_t wrench_msg_;  // decode target, reused (vectors / strings keep their capacity)
  core::SafetyState shown_state_ = core::SafetyState::kStarting;
  bool shown_fault_ = false;
  std::string base_detail_, detail_;  // the state's detail; with the rejections appended
  std::array<char, 768> rej_buf_{};
  std::int64_t rej_shown_ = 0, rej_shown_us_ = 0;  // rejections in the detail, when
};

}  // namespace reflex::safety
