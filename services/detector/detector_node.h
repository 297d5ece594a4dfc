// The detector process's LCM adapter: REFLEX_STATE (+ REFLEX_STATUS) in, REFLEX_CONTACT,
// REFLEX_WRENCH and REFLEX_STATUS out. One wrench_t per state sample (every method, thresholds,
// exceeded flags; answers_seq = the joints seq the state answers; utime = the state's utime).
// Contact events go out before the wrench of the same sample so that the safety service sees
// the class before it answers the sample. No heap allocation per sample: the wrench message and
// its encode buffer are preallocated (contact events, rare, may allocate).
#pragma once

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
      c_seq_gaps = 0, c_events = 0, c_upstream_flags = 0, c_encode_fail = 0;

 private:
  void publish_wrench(const reflex::state_t& s);
  void publish_event(const reflex::state_t& s, int method);
  void update_state();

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
};

}  // namespace reflex::detector
