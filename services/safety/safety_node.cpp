#include "safety_node.h"

#include <cmath>

#include "reflex/contact_t.hpp"
#include "reflex/core/estimator.h"
#include "reflex/joints_t.hpp"
#include "reflex/reset_t.hpp"
#include "reflex/status_t.hpp"
#include "reflex/wrench_t.hpp"

namespace reflex::safety {

// core::SafetyMode is the message's mode (lcmtypes/safety_cmd_t.lcm, the one definition); core
// cannot include the LCM types, so the service checks that they agree.
static_assert(static_cast<int>(core::SafetyMode::kRun) == reflex::safety_cmd_t::RUN &&
                  static_cast<int>(core::SafetyMode::kStop) == reflex::safety_cmd_t::STOP &&
                  static_cast<int>(core::SafetyMode::kRetract) == reflex::safety_cmd_t::RETRACT &&
                  static_cast<int>(core::SafetyMode::kRelease) == reflex::safety_cmd_t::RELEASE &&
                  static_cast<int>(core::SafetyMode::kHold) == reflex::safety_cmd_t::HOLD,
              "core::SafetyMode must equal safety_cmd_t's mode constants");

namespace {
// The status counters mirroring SafetyMachine::Counters, in publication order after "malformed"
// and "early_answers_held": a counter is added here only.
using MachineCounters = core::SafetyMachine::Counters;
struct MachineCounter {
  const char* name;
  std::int64_t MachineCounters::*value;
};
constexpr MachineCounter kMachineCounters[] = {
    {"wrenches", &MachineCounters::wrenches},
    {"joints", &MachineCounters::joints},
    {"contacts", &MachineCounters::contacts},
    {"commands", &MachineCounters::commands},
    {"resets_accepted", &MachineCounters::resets_accepted},
    {"resets_refused", &MachineCounters::resets_refused},
    {"trips_stale", &MachineCounters::trips_stale},
    {"trips_seq_gap", &MachineCounters::trips_seq_gap},
    {"trips_nonfinite", &MachineCounters::trips_nonfinite},
    {"trips_upstream", &MachineCounters::trips_upstream},
    {"timeouts_answered", &MachineCounters::timeouts_answered},
    {"reactions", &MachineCounters::reactions},
    {"out_of_order", &MachineCounters::out_of_order},
    {"duplicates", &MachineCounters::duplicates},
    {"implausible", &MachineCounters::implausible},
    {"implausible_answers", &MachineCounters::implausible_answers},
    {"second_stream", &MachineCounters::second_stream},
    {"restarts", &MachineCounters::restarts},
    {"trips_silence", &MachineCounters::trips_silence},
    {"answered_latched", &MachineCounters::answered_latched},
    {"unanswered_lost", &MachineCounters::unanswered_lost},
    {"trips_sensor", &MachineCounters::trips_sensor},
    {"pauses_excused", &MachineCounters::pauses_excused},
};
}  // namespace

SafetyNode::SafetyNode(lcm::LCM& lcm, const core::SafetyConfig& cfg, bool lockstep)
    : lcm_(lcm), sm_(cfg, lockstep), status_(lcm, "safety") {
  c_malformed_ = status_.add_counter("malformed");
  c_early_ = status_.add_counter("early_answers_held");
  for (const MachineCounter& m : kMachineCounters) c_.push_back(status_.add_counter(m.name));
  msg_.utime = msg_.seq = msg_.answers_seq = msg_.publish_mono_us = 0;
  msg_.mode = reflex::safety_cmd_t::HOLD;
  msg_.latched = false;
  for (int i = 0; i < 3; ++i) msg_.direction[i] = msg_.distance[i] = 0.0;
  msg_.reason.reserve(512);
  buf_.resize(2048);
  base_detail_.reserve(512);
  detail_.reserve(1536);
  base_detail_ = "waiting for the detector's first wrench";
  status_.set_state(reflex::status_t::STARTING, base_detail_);
  service::subscribe(lcm_, service::channel::kJoints, &SafetyNode::on_joints, this)
      ->setQueueCapacity(service::kSampleQueueCapacity);
  service::subscribe(lcm_, service::channel::kWrench, &SafetyNode::on_wrench, this)
      ->setQueueCapacity(service::kSampleQueueCapacity);
  service::subscribe(lcm_, service::channel::kContact, &SafetyNode::on_contact, this)
      ->setQueueCapacity(service::kSampleQueueCapacity);
  service::subscribe(lcm_, service::channel::kStatus, &SafetyNode::on_status, this)
      ->setQueueCapacity(service::kSampleQueueCapacity);
  service::subscribe(lcm_, service::channel::kReset, &SafetyNode::on_reset, this);
  win_.primary_method.reserve(32);
}

void SafetyNode::on_joints(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  reflex::joints_t j;
  if (!decoded(rbuf, j)) return;
  const std::int64_t now = service::mono_us();
  sm_.on_joints(j.seq, j.utime, now);
  // Held answers whose sample is here now, in seq order (early_ is kept sorted).
  int used = 0;
  while (used < early_n_ && early_[used].answers_seq <= sm_.newest_joints_seq())
    apply_wrench(early_[used++], now);
  if (used > 0) {
    for (int i = used; i < early_n_; ++i) early_[i - used] = early_[i];
    early_n_ -= used;
  }
  answer_due(now);
  update_status();
}

void SafetyNode::apply_wrench(const core::WrenchInput& w, std::int64_t now_us) {
  if (w.input_rejected) {
    // The estimator rejected this sample's sensor input (the detector passes the state's flags
    // on): a sensor fault, whatever the detector makes of the sample.
    sm_.on_sensor_fault(w.answers_seq, w.utime_us,
                        "the estimator rejected a non-finite sensor sample (state flags)");
    answer_due(now_us);
  }
  if (sm_.on_wrench(w, now_us, cmd_)) {
    publish(cmd_);
    status_.set_utime(w.utime_us);
  }
}

void SafetyNode::on_wrench(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  reflex::wrench_t& w = wrench_msg_;
  if (!decoded(rbuf, w)) return;
  // The detector names its primary method (wrench_t.primary); its exceeded flags are the
  // detector's verdict (a non-finite component is flagged there too, core::exceeds).
  const int n = static_cast<int>(w.methods.size());
  const int p = w.primary;
  win_.answers_seq = w.answers_seq;
  win_.utime_us = w.utime;
  win_.has_primary = p >= 0 && p < n;
  win_.input_rejected = (w.state_flags & core::kFlagNonFinite) != 0;
  win_.all_finite = true;
  for (const auto& e : w.methods)
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(e.wrench[a]) || !std::isfinite(e.threshold[a])) win_.all_finite = false;
  win_.primary_exceeded = false;
  if (win_.has_primary) {
    const auto& e = w.methods[static_cast<std::size_t>(p)];
    if (win_.primary_method != e.method) win_.primary_method = e.method;
    for (int a = 0; a < 3; ++a) {
      win_.primary_wrench[a] = e.wrench[a];
      win_.primary_threshold[a] = e.threshold[a];
      if (e.exceeded[a]) win_.primary_exceeded = true;
    }
  }
  const std::int64_t now = service::mono_us();
  const std::int64_t newest = sm_.newest_joints_seq();
  if (newest >= 0 && win_.answers_seq > newest && win_.answers_seq <= newest + kEarlyAhead &&
      early_n_ < kEarlyHeld) {
    int i = early_n_++;
    for (; i > 0 && early_[i - 1].answers_seq > win_.answers_seq; --i) early_[i] = early_[i - 1];
    early_[i] = win_;
    status_.inc(c_early_);
    return;  // answered when its joints sample arrives (on_joints)
  }
  apply_wrench(win_, now);
  answer_due(now);
  update_status();
}

void SafetyNode::on_contact(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  reflex::contact_t c;
  if (!decoded(rbuf, c)) return;
  core::ContactInput in;
  in.primary = c.primary;  // the detector's primary method (one config names it: the detector's)
  in.method = c.method;
  in.answers_seq = c.answers_seq;
  in.utime_us = c.utime;
  in.cls = c.contact_class == "clamping" ? core::ContactClass::kClamping
                                         : core::ContactClass::kCollision;
  for (int a = 0; a < 3; ++a) {
    in.wrench[a] = c.wrench[a];
    in.threshold[a] = c.threshold[a];
  }
  // The platform velocity of the detection sample comes with the event (no REFLEX_STATE here).
  in.xd_E = core::Vec3(c.xd_E[0], c.xd_E[1], c.xd_E[2]);
  in.has_xd = in.xd_E.allFinite();
  sm_.on_contact(in);
  answer_due(service::mono_us());
  update_status();
}

void SafetyNode::on_status(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  reflex::status_t s;
  if (!decoded(rbuf, s)) return;
  if (s.service == "safety") return;
  if (!service::status_is_from(s.service)) {  // signed by another service than it names
    count_malformed();
    return;
  }
  sm_.on_status(s.service, s.state, s.detail);
  answer_due(service::mono_us());
  update_status();
}

void SafetyNode::on_reset(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  reflex::reset_t r;
  if (!decoded(rbuf, r)) return;
  sm_.on_reset(r.operator_name, r.reason);
  update_status();
  // The reset's outcome goes out now, refused or not, with its reason.
  base_detail_ = sm_.last_reset_result();
  status_.set_state(status_.state(), base_detail_);
  status_.publish();
}

void SafetyNode::answer_due(std::int64_t now) {
  while (sm_.check_timeout(now, cmd_)) publish(cmd_);
}

std::int64_t SafetyNode::wake_deadline_us() const {
  return std::min(sm_.timeout_deadline_us(), sm_.silence_deadline_us());
}

void SafetyNode::publish(const core::SafetyCommand& c) {
  msg_.utime = c.utime_us;
  msg_.seq = seq_++;
  msg_.answers_seq = c.answers_seq;
  msg_.mode = static_cast<std::int8_t>(c.mode);
  msg_.latched = c.latched;
  for (int i = 0; i < 3; ++i) {
    msg_.direction[i] = c.direction[i];
    msg_.distance[i] = c.distance[i];
  }
  if (c.reason && msg_.reason != *c.reason) msg_.reason = *c.reason;
  msg_.publish_mono_us = service::mono_us();
  service::publish_encoded(lcm_, service::channel::kSafety, msg_, buf_);
}

void SafetyNode::update_status() {
  const auto& n = sm_.counters();
  for (std::size_t i = 0; i < c_.size(); ++i)
    status_.set_counter(c_[i], n.*kMachineCounters[i].value);
  if (sm_.state() == shown_state_ && sm_.fault_latched() == shown_fault_) return;
  shown_state_ = sm_.state();
  shown_fault_ = sm_.fault_latched();
  std::int8_t st = reflex::status_t::OK;
  switch (shown_state_) {
    case core::SafetyState::kStarting:
      st = reflex::status_t::STARTING;
      base_detail_ = "waiting for the detector's first wrench";
      break;
    case core::SafetyState::kRun:
      base_detail_ = "RUN";
      break;
    case core::SafetyState::kReacting:
    case core::SafetyState::kHold:
      st = shown_fault_ ? reflex::status_t::FAULT : reflex::status_t::STOPPED;
      base_detail_ = core::safety_state_name(shown_state_);
      base_detail_ += " (latched): ";
      base_detail_ += sm_.reason();
      break;
  }
  rej_shown_ = -1;  // the rejections go with the new detail
  detail_ = base_detail_;
  status_.set_state(st, detail_);
}

void SafetyNode::update_rejections(std::int64_t now) {
  // Rejected (implausible, duplicate, second-stream) input is named in the detail, refreshed at
  // most every 100 ms so that a flood of junk does not become a flood of status messages.
  const auto& n = sm_.counters();
  const std::int64_t rej = n.out_of_order + n.implausible + n.implausible_answers + n.restarts;
  if (rej == 0 || (rej == rej_shown_) || (rej_shown_ >= 0 && now - rej_shown_us_ < 100000)) return;
  rej_shown_ = rej;
  rej_shown_us_ = now;
  sm_.describe_rejections(rej_buf_.data(), rej_buf_.size());
  detail_ = base_detail_;
  detail_ += "; rejected input: ";
  detail_ += rej_buf_.data();
  status_.set_state(status_.state(), detail_);
}

void SafetyNode::tick(std::int64_t now, std::int64_t woke_late_us) {
  if (woke_late_us > kHostPauseUs && now >= wake_deadline_us()) sm_.excuse_pause(now, woke_late_us);
  if (now >= wake_deadline_us()) {
    // A budget is up: handle what is already queued first (bounded: a flood cannot hold the
    // deadline off for long), then answer what is still due.
    for (int i = 0; i < 64 && lcm_.handleTimeout(0) > 0; ++i) {
    }
    now = service::mono_us();
  }
  answer_due(now);
  update_status();
  update_rejections(now);
  status_.maybe_publish(now);
}

}  // namespace reflex::safety
