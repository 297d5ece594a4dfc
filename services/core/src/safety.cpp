#include "reflex/core/safety.h"

#include <algorithm>
#include <cmath>
#include <algorithm>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "reflex/core/detector.h"

namespace reflex::core {

const char* safety_state_name(SafetyState s) {
  switch (s) {
    case SafetyState::kStarting: return "STARTING";
    case SafetyState::kRun: return "RUN";
    case SafetyState::kReacting: return "REACTING";
    case SafetyState::kHold: return "HOLD";
  }
  return "?";
}

const char* safety_mode_name(SafetyMode m) {
  switch (m) {
    case SafetyMode::kRun: return "RUN";
    case SafetyMode::kStop: return "STOP";
    case SafetyMode::kRetract: return "RETRACT";
    case SafetyMode::kRelease: return "RELEASE";
    case SafetyMode::kHold: return "HOLD";
  }
  return "?";
}

bool parse_reaction(const std::string& s, SafetyMode& m) {
  if (s == "stop") m = SafetyMode::kStop;
  else if (s == "retract") m = SafetyMode::kRetract;
  else if (s == "release") m = SafetyMode::kRelease;
  else return false;
  return true;
}

namespace {
[[noreturn]] void bad(const std::string& key, const std::string& expected, const std::string& actual) {
  throw std::invalid_argument("safety config: key '" + key + "': expected " + expected + ", got " +
                              actual);
}
std::string vec(const Vec3& v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "[%.3g, %.3g, %.3g]", v[0], v[1], v[2]);
  return buf;
}
// STOPPED is not a fault: the bridge reports it while it follows a reaction / HOLD.
bool is_fault_state(int s) { return s == kStatusStale || s == kStatusFault; }
const char* status_name(int s) {
  switch (s) {
    case kStatusOk: return "OK";
    case kStatusStarting: return "STARTING";
    case kStatusStale: return "STALE";
    case kStatusFault: return "FAULT";
    case kStatusStopped: return "STOPPED";
  }
  return "UNKNOWN";
}
}  // namespace

void validate_safety_config(const SafetyConfig& c) {
  fields::validate(c, "safety config");  // every key's bounds (visit_fields in safety.h)
  const auto& known = known_upstream_services();
  std::string known_list;
  for (const auto& k : known) known_list += (known_list.empty() ? "" : ", ") + k;
  if (c.upstream_services.empty())
    bad("upstream_services", "a non-empty list of " + known_list, "an empty list");
  for (std::size_t i = 0; i < c.upstream_services.size(); ++i) {
    const std::string& u = c.upstream_services[i];
    const std::string key = "upstream_services[" + std::to_string(i) + "]";
    if (std::find(known.begin(), known.end(), u) == known.end())
      bad(key, "one of " + known_list, "'" + u + "'");
    if (std::find(c.upstream_services.begin(), c.upstream_services.begin() + i, u) !=
        c.upstream_services.begin() + i)
      bad(key, "each service once", "'" + u + "' again");
  }
  if (c.collision_reaction != SafetyMode::kStop && c.collision_reaction != SafetyMode::kRetract)
    bad("collision_reaction", "stop or retract", safety_mode_name(c.collision_reaction));
  if (c.clamping_reaction != SafetyMode::kStop && c.clamping_reaction != SafetyMode::kRetract &&
      c.clamping_reaction != SafetyMode::kRelease)
    bad("clamping_reaction", "release, retract or stop", safety_mode_name(c.clamping_reaction));
}

SafetyMachine::SafetyMachine(const SafetyConfig& cfg, bool lockstep)
    : cfg_(cfg), guard_((validate_safety_config(cfg), cfg.window)) {
  wall_timeout_us_ = lockstep ? cfg_.stale_wall_lockstep_us : cfg_.stale_wall_realtime_us;
  silence_us_ = lockstep ? cfg_.joints_silence_lockstep_us : cfg_.joints_silence_realtime_us;
  upstream_state_.assign(cfg_.upstream_services.size(), kStatusStarting);
  reason_.reserve(256);
  recent_seq_.fill(-1);
}

int SafetyMachine::upstream_index(const std::string& service) const {
  for (std::size_t i = 0; i < cfg_.upstream_services.size(); ++i)
    if (cfg_.upstream_services[i] == service) return static_cast<int>(i);
  return -1;
}

void SafetyMachine::trip(const std::string& why, std::int64_t utime_us) {
  if (state_ == SafetyState::kHold) return;  // already latched at rest: keep the first reason
  if (state_ == SafetyState::kReacting) {
    if (reaction_mode_ == SafetyMode::kStop) return;
    // A fault during a retract / release: no more motion without monitoring.
    reason_ = why + " (during " + safety_mode_name(reaction_mode_) + ": " + reason_ + ")";
  } else {
    reason_ = why;
  }
  fault_ = true;
  state_ = SafetyState::kReacting;
  reaction_mode_ = SafetyMode::kStop;
  direction_.setZero();
  distance_.setZero();
  reaction_start_utime_ = utime_us;
  reaction_start_set_ = true;
}

void SafetyMachine::react(const ContactInput& c) {
  const bool refine = state_ == SafetyState::kReacting && provisional_ && !fault_;
  if (state_ != SafetyState::kRun && state_ != SafetyState::kStarting && !refine) return;
  ++n_.reactions;
  const bool clamp = c.cls == ContactClass::kClamping;
  SafetyMode mode = clamp ? cfg_.clamping_reaction : cfg_.collision_reaction;
  Vec3 w = Vec3::Zero();
  for (int i = 0; i < 3; ++i) w[i] = c.threshold[i] > 0.0 ? c.wrench[i] / c.threshold[i] : 0.0;
  const double nw = w.norm();
  if (mode != SafetyMode::kStop && !(nw > 1e-9 && std::isfinite(nw))) mode = SafetyMode::kStop;
  direction_.setZero();
  distance_.setZero();
  if (mode == SafetyMode::kRetract) {
    direction_ = w / nw;
    distance_ = Vec3(cfg_.retract_distance_m, cfg_.retract_distance_m, cfg_.retract_rotation_rad);
  } else if (mode == SafetyMode::kRelease) {
    const Vec3 v(c.xd_E[0], c.xd_E[1], c.xd_E[2] * cfg_.release_length_m);
    const double nv = v.norm();
    const bool use_v = c.has_xd && std::isfinite(nv) && nv >= cfg_.release_min_speed_mps;
    direction_ = use_v ? Vec3(-v / nv) : Vec3(w / nw);
    distance_ = Vec3(cfg_.release_distance_m, cfg_.release_distance_m, cfg_.release_rotation_rad);
  }
  reaction_mode_ = mode;
  fault_ = false;
  state_ = SafetyState::kReacting;
  if (!refine) {
    reaction_start_utime_ = c.utime_us;
    reaction_start_set_ = true;
  }
  provisional_ = false;
  reason_ = std::string(class_name(c.cls)) + " detected by " +
            (c.method.empty() ? last_wrench_.primary_method : c.method) + " at seq " +
            std::to_string(c.answers_seq) + ", wrench " + vec(c.wrench) + " > " +
            vec(c.threshold) + ": " + safety_mode_name(mode);
}

void SafetyMachine::advance(std::int64_t utime_us) {
  if (state_ == SafetyState::kReacting && reaction_start_set_ &&
      utime_us - reaction_start_utime_ >=
          static_cast<std::int64_t>(std::llround(cfg_.reaction_duration_s * 1e6)))
    state_ = SafetyState::kHold;
}

void SafetyMachine::fill(std::int64_t seq, std::int64_t utime_us, SafetyCommand& out) {
  ++n_.commands;
  out.answers_seq = seq;
  out.utime_us = utime_us;
  out.direction.setZero();
  out.distance.setZero();
  switch (state_) {
    case SafetyState::kStarting:
      out.mode = SafetyMode::kHold;
      out.latched = false;
      out.reason = &starting_reason_;
      break;
    case SafetyState::kRun:
      out.mode = SafetyMode::kRun;
      out.latched = false;
      out.reason = &empty_;
      break;
    case SafetyState::kReacting:
      out.mode = reaction_mode_;
      out.latched = true;
      out.direction = direction_;
      out.distance = distance_;
      out.reason = &reason_;
      break;
    case SafetyState::kHold:
      out.mode = SafetyMode::kHold;
      out.latched = true;
      out.reason = &reason_;
      break;
  }
}

StreamVerdict SafetyMachine::on_joints(std::int64_t seq, std::int64_t utime_us, std::int64_t now_us) {
  ++n_.joints;
  const bool armed = state_ != SafetyState::kStarting;
  const StreamVerdict v = guard_.check(seq, utime_us);
  if (guard_.counters().second_stream > second_seen_) {
    second_seen_ = guard_.counters().second_stream;
    ++n_.second_stream;
    if (armed) {
      const StreamGuard::Rejection& r = guard_.last_second();
      trip("second joints stream: seq " + std::to_string(r.seq) + " utime " +
               std::to_string(r.utime_us) + " us interleaved with seq " + std::to_string(r.ref_seq) +
               " utime " + std::to_string(r.ref_utime_us) + " us",
           last_joints_utime_);
    }
  }
  switch (v) {
    case StreamVerdict::kDuplicate:
      ++n_.duplicates;
      ++n_.out_of_order;
      return v;
    case StreamVerdict::kOutOfOrder:
      ++n_.out_of_order;
      return v;
    case StreamVerdict::kImplausible:
      ++n_.implausible;
      return v;
    case StreamVerdict::kRestart:
      ++n_.restarts;
      if (armed)
        trip("joints stream restarted: seq " + std::to_string(last_joints_seq_) + " -> " +
                 std::to_string(seq) + ", utime " + std::to_string(last_joints_utime_) + " -> " +
                 std::to_string(utime_us) + " us",
             utime_us);
      have_joints_ = false;  // a new stream: no seq gap against the old one
      break;
    case StreamVerdict::kAccept:
      break;
  }
  if (have_joints_ && armed && seq - last_joints_seq_ - 1 > cfg_.max_seq_gap) {
    ++n_.trips_seq_gap;
    trip("joints seq gap: " + std::to_string(last_joints_seq_) + " -> " + std::to_string(seq) +
             " (> " + std::to_string(cfg_.max_seq_gap) + " missing)",
         utime_us);
  }
  have_joints_ = true;
  last_joints_seq_ = seq;
  last_joints_utime_ = utime_us;
  last_joints_arrival_us_ = now_us;
  silence_tripped_ = false;
  const int slot = static_cast<int>(seq % kPending);
  recent_seq_[slot] = seq;
  recent_utime_[slot] = utime_us;
  // The answers' budget in sample time: the joints stream runs ahead of the newest wrench.
  if (armed && have_wrench_ && utime_us - last_wrench_utime_ > cfg_.stale_sample_us &&
      !fault_latched()) {
    ++n_.trips_stale;
    trip("wrench stream stale: joints utime " + std::to_string(utime_us) + " us, newest wrench " +
             std::to_string(last_wrench_utime_) + " us (lag > " +
             std::to_string(cfg_.stale_sample_us) + " us of sample time)",
         utime_us);
  }
  if (pend_n_ == kPending) {
    // More unanswered samples than kept: the oldest loses its answer (armed: long tripped on
    // the budgets unless utime barely advances; then it trips here).
    ++n_.unanswered_lost;
    if (armed)
      trip("more than " + std::to_string(kPending) + " joints samples unanswered (oldest seq " +
               std::to_string(pend_[pend_head_].seq) + ")",
           utime_us);
    pop_pending();
  }
  Pending& p = pend_[(pend_head_ + pend_n_) % kPending];
  p.seq = seq;
  p.utime_us = utime_us;
  p.arrival_us = now_us;
  ++pend_n_;
  silence_due_ = false;
  return v;
}

void SafetyMachine::on_contact(const ContactInput& c) {
  ++n_.contacts;
  if (!c.primary) return;
  if (!answer_check(c.answers_seq, c.utime_us, "contact")) return;
  if (state_ == SafetyState::kRun || (state_ == SafetyState::kReacting && provisional_)) react(c);
}

void SafetyMachine::on_status(const std::string& service, int state, const std::string& detail) {
  const int idx = upstream_index(service);
  if (idx < 0) return;
  const int before = upstream_state_[idx];
  upstream_state_[idx] = state;
  if (is_fault_state(state) && state_ != SafetyState::kStarting &&
      (!is_fault_state(before) || state_ == SafetyState::kRun)) {
    ++n_.trips_upstream;
    trip("upstream " + service + " " + status_name(state) + ": " + detail, last_wrench_utime_);
  } else if (state == kStatusStopped && before == kStatusOk && state_ == SafetyState::kRun) {
    // The robot (or a stage) stopped while the safety commands RUN: not on the safety's command
    // (a robot-side watchdog, a driver stop, a service ending). Latch, so that the braking never
    // turns into a contact reaction.
    ++n_.trips_upstream;
    trip("upstream " + service + " STOPPED while the safety commands RUN: " + detail,
         last_joints_utime_);
  }
}

bool SafetyMachine::answer_check(std::int64_t seq, std::int64_t utime_us, const char* what) {
  const char* why = nullptr;
  if (!have_joints_ || seq > last_joints_seq_) {
    why = "ahead of the newest joints sample";
  } else if (seq < last_joints_seq_ - cfg_.window.max_seq_jump) {
    why = "far behind the newest joints sample";
  } else {
    const int slot = static_cast<int>(seq % kPending);
    if (recent_seq_[slot] == seq && recent_utime_[slot] != utime_us)
      why = "utime differs from its joints sample's";
  }
  if (!why) return true;
  ++n_.implausible_answers;
  rej_what_ = what;
  rej_why_ = why;
  rej_seq_ = seq;
  rej_utime_ = utime_us;
  rej_joints_seq_ = have_joints_ ? last_joints_seq_ : -1;
  return false;
}

bool SafetyMachine::plausible_answer(std::int64_t seq, std::int64_t utime_us, const char* what) {
  return answer_check(seq, utime_us, what);
}

void SafetyMachine::on_sensor_fault(std::int64_t seq, std::int64_t utime_us, const char* what) {
  if (state_ == SafetyState::kStarting) return;  // the estimator's FAULT status trips at arming
  if (!answer_check(seq, utime_us, "state")) return;
  ++n_.trips_sensor;
  trip(std::string("sensor fault: ") + what + " (joints seq " + std::to_string(seq) + ")", utime_us);
}

bool SafetyMachine::on_wrench(const WrenchInput& w, std::int64_t now_us, SafetyCommand& out) {
  (void)now_us;
  ++n_.wrenches;
  if (!answer_check(w.answers_seq, w.utime_us, "wrench")) return false;
  if (have_wrench_ && w.answers_seq <= last_wrench_seq_) {
    ++n_.out_of_order;
    return false;
  }
  const bool armed = state_ != SafetyState::kStarting;
  if (have_wrench_ && armed && w.answers_seq - last_wrench_seq_ - 1 > cfg_.max_seq_gap) {
    ++n_.trips_seq_gap;
    trip("wrench answers_seq gap: " + std::to_string(last_wrench_seq_) + " -> " +
             std::to_string(w.answers_seq) + " (> " + std::to_string(cfg_.max_seq_gap) +
             " missing)",
         w.utime_us);
  }
  have_wrench_ = true;
  last_wrench_seq_ = w.answers_seq;
  last_wrench_utime_ = w.utime_us;
  last_wrench_ = w;
  // It answers its pending sample; older pending ones lost their wrench (the gap check above).
  bool answers = false;
  while (pend_n_ > 0 && pend_[pend_head_].seq <= w.answers_seq) {
    answers = pend_[pend_head_].seq == w.answers_seq;
    pop_pending();
  }

  if (!w.all_finite) {
    ++n_.trips_nonfinite;
    trip("non-finite wrench at seq " + std::to_string(w.answers_seq), w.utime_us);
  } else if (state_ == SafetyState::kStarting) {
    state_ = SafetyState::kRun;
    for (std::size_t i = 0; i < upstream_state_.size(); ++i)
      if (is_fault_state(upstream_state_[i])) {
        ++n_.trips_upstream;
        trip("upstream " + cfg_.upstream_services[i] + " " + status_name(upstream_state_[i]) +
                 " at start",
             w.utime_us);
        break;
      }
    if (n_.second_stream > 0) {
      const StreamGuard::Rejection& r = guard_.last_second();
      trip("second joints stream at start: seq " + std::to_string(r.seq) + " utime " +
               std::to_string(r.utime_us) + " us beside seq " + std::to_string(r.ref_seq),
           w.utime_us);
    }
  }
  if (have_joints_ && last_joints_utime_ - w.utime_us > cfg_.stale_sample_us) {
    ++n_.trips_stale;
    trip("wrench stream stale: wrench utime " + std::to_string(w.utime_us) +
             " us behind joints utime " + std::to_string(last_joints_utime_) + " us by > " +
             std::to_string(cfg_.stale_sample_us) + " us",
         w.utime_us);
  }
  if (state_ == SafetyState::kRun) {
    if (!w.has_primary) {
      trip("the wrench names no primary method of the detector", w.utime_us);
    } else if (w.primary_exceeded) {
      // No contact event came first (or the detector is still inside an earlier episode).
      ContactInput c;
      c.primary = true;
      c.method = w.primary_method;
      c.answers_seq = w.answers_seq;
      c.utime_us = w.utime_us;
      c.wrench = w.primary_wrench;
      c.threshold = w.primary_threshold;
      react(c);
      provisional_ = true;
    }
  }
  advance(w.utime_us);
  if (!answers) return false;
  fill(w.answers_seq, w.utime_us, out);
  return true;
}

std::int64_t SafetyMachine::timeout_deadline_us() const {
  if (pend_n_ == 0 && !silence_due_) return std::numeric_limits<std::int64_t>::max();
  if (silence_due_ || fault_latched()) return 0;  // due now
  return pend_[pend_head_].arrival_us + wall_timeout_us_;
}

std::int64_t SafetyMachine::silence_deadline_us() const {
  if (state_ == SafetyState::kStarting || !have_joints_ || fault_latched() || silence_tripped_)
    return std::numeric_limits<std::int64_t>::max();
  return last_joints_arrival_us_ + silence_us_;
}

bool SafetyMachine::excuse_pause(std::int64_t now_us, std::int64_t late_us) {
  if (late_us <= 0 || late_us > silence_us_) return false;
  ++n_.pauses_excused;
  // Every deadline is at least kPauseGraceUs away: the stages run first.
  for (int i = 0; i < pend_n_; ++i) {
    Pending& p = pend_[(pend_head_ + i) % kPending];
    p.arrival_us = std::max(p.arrival_us, now_us + kPauseGraceUs - wall_timeout_us_);
  }
  if (have_joints_)
    last_joints_arrival_us_ = std::max(last_joints_arrival_us_, now_us + kPauseGraceUs - silence_us_);
  return true;
}

bool SafetyMachine::check_timeout(std::int64_t now_us, SafetyCommand& out) {
  if (pend_n_ > 0) {
    const Pending p = pend_[pend_head_];
    const bool expired = now_us - p.arrival_us >= wall_timeout_us_;
    if (fault_latched() || expired) {
      pop_pending();
      if (fault_latched()) {
        ++n_.answered_latched;
      } else {
        ++n_.timeouts_answered;
        if (state_ != SafetyState::kStarting) {
          ++n_.trips_stale;
          trip("no wrench for joints seq " + std::to_string(p.seq) + " within " +
                   std::to_string(wall_timeout_us_) + " us wall time",
               p.utime_us);
        }
      }
      advance(p.utime_us);
      fill(p.seq, p.utime_us, out);
      return true;
    }
  }
  if (!silence_due_ && now_us >= silence_deadline_us()) {
    ++n_.trips_silence;
    trip("no joints sample for " + std::to_string(now_us - last_joints_arrival_us_) +
             " us wall time after seq " + std::to_string(last_joints_seq_) + " (budget " +
             std::to_string(silence_us_) + " us)",
         last_joints_utime_);
    silence_due_ = true;
    silence_tripped_ = true;
  }
  if (silence_due_) {
    // The overdue sample is the next one: the STOP answers it (robot-side drivers take a latched
    // STOP whatever it answers).
    silence_due_ = false;
    fill(last_joints_seq_ + 1, last_joints_utime_, out);
    return true;
  }
  return false;
}

int SafetyMachine::describe_rejections(char* buf, std::size_t n) const {
  if (n == 0) return 0;
  int len = guard_.describe(buf, n, "REFLEX_JOINTS");
  if (n_.implausible_answers > 0 && len >= 0 && static_cast<std::size_t>(len) + 1 < n) {
    const int more = std::snprintf(
        buf + len, n - static_cast<std::size_t>(len),
        "; answers: %lld rejected (newest: %s answering seq %lld utime %lld us: %s, newest joints seq %lld)",
        static_cast<long long>(n_.implausible_answers), rej_what_, static_cast<long long>(rej_seq_),
        static_cast<long long>(rej_utime_), rej_why_, static_cast<long long>(rej_joints_seq_));
    if (more > 0) len += more;
  }
  return static_cast<std::size_t>(len) >= n ? static_cast<int>(n - 1) : len;
}

bool SafetyMachine::on_reset(const std::string& operator_name, const std::string& why) {
  auto refuse = [&](const std::string& msg) {
    ++n_.resets_refused;
    reset_msg_ = "reset by '" + operator_name + "' refused: " + msg;
    return false;
  };
  if (!latched()) return refuse(std::string("not latched (state ") + safety_state_name(state_) + ")");
  if (state_ == SafetyState::kReacting) return refuse("reaction still running");
  if (!have_wrench_) return refuse("no wrench received");
  if (!last_wrench_.all_finite) return refuse("newest wrench is non-finite");
  if (!last_wrench_.has_primary) return refuse("primary method missing in the newest wrench");
  if (last_wrench_.primary_exceeded)
    return refuse("detector still sees contact: " + last_wrench_.primary_method + " " +
                  vec(last_wrench_.primary_wrench) + " exceeds " +
                  vec(last_wrench_.primary_threshold));
  for (std::size_t i = 0; i < upstream_state_.size(); ++i)
    if (is_fault_state(upstream_state_[i]))
      return refuse("upstream " + cfg_.upstream_services[i] + " is " +
                    status_name(upstream_state_[i]));
  if (have_joints_ && last_joints_utime_ - last_wrench_utime_ > cfg_.stale_sample_us)
    return refuse("wrench stream stale");
  ++n_.resets_accepted;
  reset_msg_ = "reset by '" + operator_name + "' accepted (" + why + "), was: " + reason_;
  reason_.clear();
  state_ = SafetyState::kRun;
  fault_ = false;
  provisional_ = false;
  reaction_start_set_ = false;
  silence_due_ = false;
  silence_tripped_ = false;  // a stream still silent trips again at once
  return true;
}

}  // namespace reflex::core
