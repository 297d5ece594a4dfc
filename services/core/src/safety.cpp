#include "reflex/core/safety.h"

#include <algorithm>
#include <cmath>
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

namespace {
[[noreturn]] void bad(const std::string& key, const std::string& expected, const std::string& actual) {
  throw std::invalid_argument("safety config: key '" + key + "': expected " + expected + ", got " +
                              actual);
}
std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}
void range(const std::string& key, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi)) bad(key, "a number in [" + num(lo) + ", " + num(hi) + "]", num(v));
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
  if (!is_method_name(c.primary_method))
    bad("primary_method",
        "a detector method: direct_ekf, direct_numeric or mo_k<gain> (0 < gain <= " +
            num(kMaxMoGainPerS) + " 1/s, spelled as the detector does, e.g. mo_k135)",
        "'" + c.primary_method + "'");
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
  if (c.collision_reaction != "stop" && c.collision_reaction != "retract")
    bad("collision_reaction", "stop or retract", "'" + c.collision_reaction + "'");
  if (c.clamping_reaction != "stop" && c.clamping_reaction != "retract" &&
      c.clamping_reaction != "release")
    bad("clamping_reaction", "release, retract or stop", "'" + c.clamping_reaction + "'");
  range("retract_distance_m", c.retract_distance_m, 0.0, 0.2);
  range("retract_rotation_rad", c.retract_rotation_rad, 0.0, 0.5);
  range("release_distance_m", c.release_distance_m, 0.0, 0.2);
  range("release_rotation_rad", c.release_rotation_rad, 0.0, 0.5);
  range("release_length_m", c.release_length_m, 1e-3, 10.0);
  range("release_min_speed_mps", c.release_min_speed_mps, 0.0, 10.0);
  range("reaction_duration_s", c.reaction_duration_s, 1e-3, 10.0);
  range("stale_sample_us", static_cast<double>(c.stale_sample_us), 1.0, 1e7);
  range("stale_wall_realtime_us", static_cast<double>(c.stale_wall_realtime_us), 1.0, 1e7);
  range("stale_wall_lockstep_us", static_cast<double>(c.stale_wall_lockstep_us), 1.0, 6e7);
  range("max_seq_gap", c.max_seq_gap, 0, 1000);
}

SafetyMachine::SafetyMachine(const SafetyConfig& cfg, bool lockstep) : cfg_(cfg) {
  validate_safety_config(cfg_);
  wall_timeout_us_ = lockstep ? cfg_.stale_wall_lockstep_us : cfg_.stale_wall_realtime_us;
  upstream_state_.assign(cfg_.upstream_services.size(), kStatusStarting);
  reason_.reserve(256);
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
  const std::string& how = clamp ? cfg_.clamping_reaction : cfg_.collision_reaction;
  SafetyMode mode = how == "retract" ? SafetyMode::kRetract
                    : how == "release" ? SafetyMode::kRelease
                                       : SafetyMode::kStop;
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
  reason_ = std::string(class_name(c.cls)) + " detected by " + cfg_.primary_method + " at seq " +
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

void SafetyMachine::on_joints(std::int64_t seq, std::int64_t utime_us, std::int64_t now_us) {
  ++n_.joints;
  const bool armed = state_ != SafetyState::kStarting;
  if (have_joints_ && seq <= last_joints_seq_) {
    ++n_.out_of_order;
    return;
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
  if (armed && have_wrench_ && utime_us - last_wrench_utime_ > cfg_.stale_sample_us) {
    ++n_.trips_stale;
    trip("wrench stream stale: joints utime " + std::to_string(utime_us) + " us, newest wrench " +
             std::to_string(last_wrench_utime_) + " us (lag > " +
             std::to_string(cfg_.stale_sample_us) + " us)",
         utime_us);
  }
  pending_ = true;
  pending_seq_ = seq;
  pending_utime_ = utime_us;
  pending_since_us_ = now_us;
}

void SafetyMachine::on_contact(const ContactInput& c) {
  ++n_.contacts;
  if (!c.primary) return;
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
  }
}

void SafetyMachine::on_wrench(const WrenchInput& w, std::int64_t now_us, SafetyCommand& out) {
  ++n_.wrenches;
  if (have_wrench_ && w.answers_seq <= last_wrench_seq_) {
    ++n_.out_of_order;
    fill(w.answers_seq, w.utime_us, out);
    return;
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
  if (pending_ && w.answers_seq >= pending_seq_) pending_ = false;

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
      trip("primary method " + cfg_.primary_method + " missing in the wrench", w.utime_us);
    } else if (w.primary_exceeded) {
      // No contact event came first (or the detector is still inside an earlier episode).
      ContactInput c;
      c.primary = true;
      c.answers_seq = w.answers_seq;
      c.utime_us = w.utime_us;
      c.wrench = w.primary_wrench;
      c.threshold = w.primary_threshold;
      react(c);
      provisional_ = true;
    }
  }
  advance(w.utime_us);
  fill(w.answers_seq, w.utime_us, out);
}

std::int64_t SafetyMachine::timeout_deadline_us() const {
  return pending_ ? pending_since_us_ + wall_timeout_us_ : std::numeric_limits<std::int64_t>::max();
}

bool SafetyMachine::check_timeout(std::int64_t now_us, SafetyCommand& out) {
  if (!pending_ || now_us - pending_since_us_ < wall_timeout_us_) return false;
  pending_ = false;
  ++n_.timeouts_answered;
  if (state_ != SafetyState::kStarting) {
    ++n_.trips_stale;
    trip("no wrench for joints seq " + std::to_string(pending_seq_) + " within " +
             std::to_string(wall_timeout_us_) + " us wall time",
         pending_utime_);
  }
  advance(pending_utime_);
  fill(pending_seq_, pending_utime_, out);
  return true;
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
    return refuse("detector still sees contact: " + cfg_.primary_method + " " +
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
  return true;
}

}  // namespace reflex::core
