// Safety reaction state machine (pure logic; the reflex-safety process feeds it LCM messages).
//
//   STARTING --first valid wrench--> RUN --primary contact--> REACTING --reaction_duration_s--> HOLD
//                                      \--any fault--------> REACTING (STOP) --> HOLD
//   HOLD (and REACTING) are latched: only an accepted operator reset returns to RUN; a reset is
//   refused (with the reason) while the primary method still exceeds its threshold in the newest
//   wrench, while the reaction is still running, while an upstream service is STALE / FAULT, or while the newest wrench is non-finite or stale. It never resumes by itself.
//
// Reactions per contact class (config): collision -> stop | retract, clamping -> release | stop |
// retract. RETRACT / RELEASE carry direction d and distance D with the displacement
// Delta x_E = d .* D (elementwise, [m, m, rad]). d is the unit vector of the estimated external
// wrench normalised per axis by the primary thresholds, w = F^_ext ./ thr, d = w / |w|: the
// environment pushes the robot along +F^_ext, so moving along d moves away from it (it is -F^
// for the force the robot exerts on the person). RELEASE reverses the approach: a clamp closes
// because the robot moved (the sim's elbow clamp: the passive joint folds as the platform moves),
// so d = -(xd ./ [1, 1, 1 / release_length_m]) normalised, the platform velocity at the detection
// sample; moving along F^ can fold the clamping joint further (seen in the sim). Without a usable
// velocity (|v| < release_min_speed_mps) RELEASE falls back to the wrench direction. STOP has
// d = D = 0.
//
// Fail-safe (each trips a latched STOP with the reason): the wrench stream stale in sample time
// (newest joints utime - newest wrench utime > stale_sample_us) or in wall time (the pending
// joints sample unanswered after stale_wall_us: it is then answered with STOP), answers_seq or
// joints seq gaps > max_seq_gap, non-finite wrench values, an upstream service STALE / FAULT
// (STOPPED is not a fault: the bridge reports it while following a reaction). Until the first wrench arrives (STARTING) a missing answer is HOLD without latching.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "reflex/core/isolation.h"
#include "reflex/core/robot_config.h"

namespace reflex::core {

// Values of safety_cmd_t's mode constants.
enum class SafetyMode : std::int8_t { kRun = 0, kStop = 1, kRetract = 2, kRelease = 3, kHold = 4 };
enum class SafetyState : int { kStarting = 0, kRun = 1, kReacting = 2, kHold = 3 };
const char* safety_state_name(SafetyState s);
const char* safety_mode_name(SafetyMode m);

// Services whose status the safety may watch (upstream_services): the pipeline's producers.
inline const std::vector<std::string>& known_upstream_services() {
  static const std::vector<std::string> k{"bridge", "estimator", "detector"};
  return k;
}

struct SafetyConfig {
  // Method whose contacts trigger a reaction: a name a detector bank can produce (direct_ekf,
  // direct_numeric, mo_k<gain> with 0 < gain <= 1e4 1/s, spelled as the detector spells it:
  // core::is_method_name). The safety cannot see the detector's config: a method that detector
  // does not run is caught at the first wrench (a latched STOP "primary method ... missing").
  std::string primary_method = "direct_ekf";
  std::string collision_reaction = "retract";  // "stop" or "retract"
  std::string clamping_reaction = "release";   // "release", "retract" or "stop"
  double retract_distance_m = 0.02;    // [m] translational retract displacement, 0..0.2
  double retract_rotation_rad = 0.02;  // [rad] rotational retract displacement, 0..0.5
  double release_distance_m = 0.03;    // [m] translational release displacement, 0..0.2
  double release_rotation_rad = 0.05;  // [rad] rotational release displacement, 0..0.5
  double release_length_m = 0.2;       // [m] weighs the rotation rate against the speed, > 0
  double release_min_speed_mps = 0.01; // [m/s] slower: release along the wrench instead, >= 0
  // [s] sample time the reaction is commanded before HOLD, 0.001..10; longer than the bridge's
  // retract / release move (a mode change to HOLD brakes whatever motion is left).
  double reaction_duration_s = 1.0;
  std::int64_t stale_sample_us = 5000;            // [us] joints-vs-wrench sample-time lag, > 0
  std::int64_t stale_wall_realtime_us = 5000;     // [us] wall timeout per sample, --mode realtime
  std::int64_t stale_wall_lockstep_us = 500000;   // [us] wall timeout per sample, --mode lockstep
  int max_seq_gap = 2;                 // [samples] missing samples tolerated in a row, >= 0
  // Services whose STALE / FAULT status trips the stop: non-empty, each of
  // known_upstream_services() at most once.
  std::vector<std::string> upstream_services{"bridge", "estimator", "detector"};
};
// Throws std::invalid_argument naming key, expected and actual value.
void validate_safety_config(const SafetyConfig& c);

struct SafetyCommand {
  std::int64_t answers_seq = -1;  // joints seq answered
  std::int64_t utime_us = 0;      // [us] sample time of the answered sample
  SafetyMode mode = SafetyMode::kHold;
  bool latched = false;
  Vec3 direction = Vec3::Zero();  // unit, platform coordinates (x, y, phi)
  Vec3 distance = Vec3::Zero();   // [m, m, rad]
  const std::string* reason = nullptr;  // points into the machine; valid until the next call
};

struct WrenchInput {
  std::int64_t answers_seq = 0;
  std::int64_t utime_us = 0;
  bool has_primary = false;       // the primary method is in the message
  Vec3 primary_wrench = Vec3::Zero();     // [N, N, Nm]
  Vec3 primary_threshold = Vec3::Zero();  // [N, N, Nm]
  bool primary_exceeded = false;  // any component
  bool all_finite = true;         // every method's wrench and threshold finite
};

struct ContactInput {
  bool primary = false;
  std::int64_t answers_seq = 0;
  std::int64_t utime_us = 0;
  ContactClass cls = ContactClass::kCollision;
  Vec3 wrench = Vec3::Zero();     // [N, N, Nm]
  Vec3 threshold = Vec3::Zero();  // [N, N, Nm]
  bool has_xd = false;            // platform velocity at the detection sample known
  Vec3 xd_E = Vec3::Zero();       // [m/s, m/s, rad/s]
};

// status_t state values.
constexpr int kStatusOk = 0, kStatusStarting = 1, kStatusStale = 2, kStatusFault = 3,
              kStatusStopped = 4;

class SafetyMachine {
 public:
  // lockstep selects the wall timeout. Throws std::invalid_argument on a bad config.
  SafetyMachine(const SafetyConfig& cfg, bool lockstep);

  // A joints sample k arrived at wall time now_us [us, monotonic].
  void on_joints(std::int64_t seq, std::int64_t utime_us, std::int64_t now_us);
  // A contact event (only primary ones act). In RUN it starts the reaction of its class; during
  // a reaction that the wrench alone started (provisional, class assumed collision) it sets the
  // class's reaction (e.g. RETRACT -> RELEASE for a clamp), keeping the reaction's start time.
  void on_contact(const ContactInput& c);
  // An upstream status (service name, status_t state, detail).
  void on_status(const std::string& service, int state, const std::string& detail);
  // A wrench sample: writes the command answering it.
  void on_wrench(const WrenchInput& w, std::int64_t now_us, SafetyCommand& out);
  // Call often: true (and out) when the pending joints sample timed out and must be answered now.
  bool check_timeout(std::int64_t now_us, SafetyCommand& out);
  // [us, monotonic] when check_timeout will next answer a pending sample; INT64_MAX if none is
  // pending. The service polls until then instead of ticking (no wake-ups between messages).
  std::int64_t timeout_deadline_us() const;
  // Operator reset. Returns true if accepted; reason() says why not.
  bool on_reset(const std::string& operator_name, const std::string& why);

  SafetyState state() const { return state_; }
  bool latched() const { return state_ == SafetyState::kReacting || state_ == SafetyState::kHold; }
  const std::string& reason() const { return reason_; }             // of the current state
  // The latch came from a fail-safe trip (not from a contact reaction).
  bool fault_latched() const { return latched() && fault_; }
  const std::string& last_reset_result() const { return reset_msg_; }

  struct Counters {
    std::int64_t wrenches = 0, joints = 0, contacts = 0, commands = 0;
    std::int64_t resets_accepted = 0, resets_refused = 0;
    std::int64_t trips_stale = 0, trips_seq_gap = 0, trips_nonfinite = 0, trips_upstream = 0;
    std::int64_t timeouts_answered = 0, reactions = 0, out_of_order = 0;
  };
  const Counters& counters() const { return n_; }

 private:
  void trip(const std::string& why, std::int64_t utime_us);
  void react(const ContactInput& c);
  void fill(std::int64_t seq, std::int64_t utime_us, SafetyCommand& out);
  void advance(std::int64_t utime_us);
  int upstream_index(const std::string& service) const;

  SafetyConfig cfg_;
  std::int64_t wall_timeout_us_;
  SafetyState state_ = SafetyState::kStarting;
  SafetyMode reaction_mode_ = SafetyMode::kStop;
  Vec3 direction_ = Vec3::Zero();
  Vec3 distance_ = Vec3::Zero();
  std::int64_t reaction_start_utime_ = 0;
  bool reaction_start_set_ = false;
  bool fault_ = false;
  bool provisional_ = false;  // reaction started from the wrench alone (class not known yet)
  std::string reason_;
  std::string reset_msg_;
  const std::string empty_;
  const std::string starting_reason_{"waiting for the detector's first wrench"};

  // Streams.
  bool have_joints_ = false, have_wrench_ = false;
  std::int64_t last_joints_seq_ = 0, last_joints_utime_ = 0;
  std::int64_t last_wrench_seq_ = 0, last_wrench_utime_ = 0;
  bool pending_ = false;  // joints sample waiting for its wrench
  std::int64_t pending_seq_ = 0, pending_utime_ = 0, pending_since_us_ = 0;
  WrenchInput last_wrench_{};
  std::vector<int> upstream_state_;  // per upstream service, last status state
  Counters n_;
};

}  // namespace reflex::core
