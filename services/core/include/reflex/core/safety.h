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
// Its own deadline. Every accepted joints sample is pending until its wrench answers it. The
// machine stops and latches on its own -- and the STOP answers every pending sample at once --
// when an answer is late by more than its budget in sample time (the joints utime runs more than
// stale_sample_us ahead of the newest wrench) or in wall time (a pending sample older than
// stale_wall_*_us since its arrival), and when joint samples stop arriving (none for
// joints_silence_*_us: a STOP answering the next, overdue seq). The answer budgets sit between
// the host's producer pauses (5-7 ms seen on the VM) and the robot-side watchdog (the bridge's
// watchdog_ms, 10 ms of sample time: the STOP for the 9th unanswered sample reaches it first).
// A pause of the producer of the joints delays the samples themselves, so no per-sample timer
// runs; a pause of the estimator / detector delays the answer; a pause of the whole host (this
// process wakes late from its wait, excuse_pause) is not held against the stages. Once
// fault-latched, every new joints sample is answered at once (a STOP / HOLD needs no wrench); a
// wrench for an answered sample is not answered twice.
//
// Other fail-safe trips (each a latched STOP with the reason): answers_seq or joints seq gaps >
// max_seq_gap, non-finite wrench values, a sensor sample the estimator rejected (state flags), an
// upstream service STALE / FAULT, or an upstream service going from OK to STOPPED while the
// safety commands RUN (the robot stopped on something other than the safety: its watchdog, a
// driver stop; STOPPED while following a reaction is no fault). Until the first wrench arrives
// (STARTING) a missing answer is HOLD without latching.
//
// Plausibility (issue 19). The joints stream goes through a StreamGuard (stream_guard.h):
// duplicates, old and implausible samples (far ahead / behind, seq and utime disagreeing) are
// counted and never adopted; a second interleaved joints stream, or a restart of the stream,
// trips the stop. Answers (wrench, state, contact) must answer a joints sample the machine has
// seen: ahead of the newest joints seq, further behind than the window, or with a utime other
// than that sample's, they are rejected and counted (a rogue wrench one sample ahead can no
// longer make the real ones look out of order).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "reflex/core/isolation.h"
#include "reflex/core/robot_config.h"
#include "reflex/core/stream_guard.h"

namespace reflex::core {

// Values of safety_cmd_t's mode constants.
enum class SafetyMode : std::int8_t { kRun = 0, kStop = 1, kRetract = 2, kRelease = 3, kHold = 4 };
enum class SafetyState : int { kStarting = 0, kRun = 1, kReacting = 2, kHold = 3 };
const char* safety_state_name(SafetyState s);
const char* safety_mode_name(SafetyMode m);
// A reaction as the config writes it ("stop", "retract", "release"; case-sensitive) into m;
// false for anything else (RUN and HOLD are no reactions).
bool parse_reaction(const std::string& s, SafetyMode& m);

// Services whose status the safety may watch (upstream_services): the pipeline's producers.
inline const std::vector<std::string>& known_upstream_services() {
  static const std::vector<std::string> k{"bridge", "estimator", "detector"};
  return k;
}

struct SafetyConfig {
  // No primary_method: the detector names its primary method (its config's primary_method, the
  // one place) in every wrench_t and contact_t, and the safety reacts to that method. A safety
  // config still carrying the key is refused (safety_yaml.cpp: kRemovedPrimaryMethod).
  SafetyMode collision_reaction = SafetyMode::kRetract;  // kStop or kRetract (YAML "stop" | "retract")
  SafetyMode clamping_reaction = SafetyMode::kRelease;   // kRelease, kRetract or kStop
  double retract_distance_m = 0.02;    // [m] translational retract displacement, 0..0.2
  double retract_rotation_rad = 0.02;  // [rad] rotational retract displacement, 0..0.5
  double release_distance_m = 0.03;    // [m] translational release displacement, 0..0.2
  double release_rotation_rad = 0.05;  // [rad] rotational release displacement, 0..0.5
  double release_length_m = 0.2;       // [m] weighs the rotation rate against the speed, > 0
  double release_min_speed_mps = 0.01; // [m/s] slower: release along the wrench instead, >= 0
  // [s] sample time the reaction is commanded before HOLD, 0.001..10; longer than the bridge's
  // retract / release move (a mode change to HOLD brakes whatever motion is left).
  double reaction_duration_s = 1.0;
  // [us] sample-time budget of the answers: newest joints utime - newest wrench utime above this
  // stops, 1..1e7. 8000: a 7 ms stall of the estimator / detector passes, a dead one is stopped at
  // the 9th unanswered sample, before the robot-side watchdog (10 ms).
  std::int64_t stale_sample_us = 8000;
  // [us] wall-time budget of an answer, --mode realtime, 1..1e7: a joints sample waiting longer
  // for its wrench stops. Above the host's pauses (5-7 ms), below the robot-side watchdog (10 ms).
  std::int64_t stale_wall_realtime_us = 8000;
  std::int64_t stale_wall_lockstep_us = 500000;   // [us] the same for --mode lockstep, 1..6e7
  // [us] no joints sample for longer stops, --mode realtime, 1..1e7. The producer of the joints
  // has its own watchdog (the robot-side one, 10 ms): the safety latches once that one would
  // have stopped. Also the longest pause of this process that is excused (excuse_pause).
  std::int64_t joints_silence_realtime_us = 10000;
  // [us] the same for --mode lockstep, 1..6e7: there sample time is the pipeline's own, the check
  // only finds a dead producer; generous against the stalls of a loaded machine (126 ms seen).
  std::int64_t joints_silence_lockstep_us = 2000000;
  int max_seq_gap = 2;                 // [samples] missing samples tolerated in a row, >= 0
  // Plausibility window of the joints stream and of the answers to it (stream_guard.h):
  // max_seq_jump [samples] 1..1e9, max_utime_jump_us [us] 1..1e12.
  StreamWindow window{};
  // Services whose STALE / FAULT status trips the stop: non-empty, each of
  // known_upstream_services() at most once.
  std::vector<std::string> upstream_services{"bridge", "estimator", "detector"};
};

// The safety config's keys, once (fields.h): reading, validation, the written YAML and the
// key reference all come from this list.
template <class V>
void visit_fields(V& v, SafetyConfig& c) {
  using fields::closed;
  v.choice("collision_reaction", c.collision_reaction,
           {{"stop", SafetyMode::kStop}, {"retract", SafetyMode::kRetract}},
           {"", {}, "retract: along the estimated external wrench, away from the contact"});
  v.choice("clamping_reaction", c.clamping_reaction,
           {{"release", SafetyMode::kRelease}, {"retract", SafetyMode::kRetract}, {"stop", SafetyMode::kStop}},
           {"", {}, "release: reverse the approach motion"});
  v.field("retract_distance_m", c.retract_distance_m, {"m", closed(0, 0.2), "translational retract displacement"});
  v.field("retract_rotation_rad", c.retract_rotation_rad, {"rad", closed(0, 0.5), "rotational retract displacement"});
  v.field("release_distance_m", c.release_distance_m, {"m", closed(0, 0.2), "translational release displacement"});
  v.field("release_rotation_rad", c.release_rotation_rad, {"rad", closed(0, 0.5), "rotational release displacement"});
  v.field("release_length_m", c.release_length_m,
          {"m", closed(1e-3, 10), "release direction -(xd, yd, length * phid), normalised"});
  v.field("release_min_speed_mps", c.release_min_speed_mps,
          {"m/s", closed(0, 10), "slower at the detection: release along the wrench instead"});
  v.field("reaction_duration_s", c.reaction_duration_s,
          {"s", closed(1e-3, 10), "sample time the reaction is commanded before the latched HOLD"});
  v.field("stale_sample_us", c.stale_sample_us,
          {"us", closed(1, 1e7), "newest joints utime - newest wrench utime above this: stop"});
  v.field("stale_wall_realtime_us", c.stale_wall_realtime_us,
          {"us", closed(1, 1e7), "wall time a joints sample may wait for its wrench (--mode realtime)"});
  v.field("stale_wall_lockstep_us", c.stale_wall_lockstep_us, {"us", closed(1, 6e7), "the same in --mode lockstep"});
  v.field("joints_silence_realtime_us", c.joints_silence_realtime_us,
          {"us", closed(1, 1e7), "no joints sample for longer: stop (--mode realtime)"});
  v.field("joints_silence_lockstep_us", c.joints_silence_lockstep_us,
          {"us", closed(1, 6e7), "the same in --mode lockstep (only a dead producer)"});
  v.field("max_seq_gap", c.max_seq_gap, {"samples", closed(0, 1000), "missing joints / wrench samples tolerated in a row"});
  v.group("window", "plausibility of the joints stream and of the answers to it",
          [&](V& g) { visit_fields(g, c.window); });
  v.field("upstream_services", c.upstream_services,
          {"", {}, "STALE / FAULT from these stops and latches (non-empty; each of bridge, estimator, detector once)"});
}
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
  bool has_primary = false;       // the message names its primary method (wrench_t.primary valid)
  std::string primary_method;     // its name, for the reasons (short: no allocation)
  Vec3 primary_wrench = Vec3::Zero();     // [N, N, Nm]
  Vec3 primary_threshold = Vec3::Zero();  // [N, N, Nm]
  bool primary_exceeded = false;  // any component: the detector's exceeded flags, not recomputed
  bool all_finite = true;         // every method's wrench and threshold finite
  // The estimator rejected this sample's sensor input (wrench_t.state_flags, kFlagNonFinite): a
  // sensor fault (on_sensor_fault), whatever the wrench says.
  bool input_rejected = false;
};

struct ContactInput {
  bool primary = false;           // the detector's primary method (contact_t.primary)
  std::string method;             // its name (contact_t.method), for the reason
  std::int64_t answers_seq = 0;
  std::int64_t utime_us = 0;
  ContactClass cls = ContactClass::kCollision;
  Vec3 wrench = Vec3::Zero();     // [N, N, Nm]
  Vec3 threshold = Vec3::Zero();  // [N, N, Nm]
  bool has_xd = false;            // platform velocity at the detection sample known (finite)
  Vec3 xd_E = Vec3::Zero();       // [m/s, m/s, rad/s] contact_t.xd_E: the detector's state of sample k
};

// status_t state values.
constexpr int kStatusOk = 0, kStatusStarting = 1, kStatusStale = 2, kStatusFault = 3,
              kStatusStopped = 4;

class SafetyMachine {
 public:
  // lockstep selects the wall timeout. Throws std::invalid_argument on a bad config.
  SafetyMachine(const SafetyConfig& cfg, bool lockstep);

  // A joints sample k arrived at wall time now_us [us, monotonic]. Returns the plausibility
  // verdict (only accepted samples become pending). Call check_timeout afterwards: a trip here,
  // or a fault latch, answers pending samples at once.
  StreamVerdict on_joints(std::int64_t seq, std::int64_t utime_us, std::int64_t now_us);
  // A contact event (only primary ones act). In RUN it starts the reaction of its class; during
  // a reaction that the wrench alone started (provisional, class assumed collision) it sets the
  // class's reaction (e.g. RETRACT -> RELEASE for a clamp), keeping the reaction's start time.
  void on_contact(const ContactInput& c);
  // An upstream status (service name, status_t state, detail).
  void on_status(const std::string& service, int state, const std::string& detail);
  // A wrench sample. True when out is the answer to publish: the wrench answers a pending joints
  // sample. False for a rejected wrench (implausible, out of order) and for a sample already
  // answered (by a timeout, or at once while fault-latched): nothing is answered twice.
  bool on_wrench(const WrenchInput& w, std::int64_t now_us, SafetyCommand& out);
  // True if answers_seq / utime_us (of a state or contact message) answer a joints sample this
  // machine has seen (not ahead of the newest joints seq, within the window, the sample's own
  // utime); otherwise counts the rejection and returns false. what: the message kind, for status.
  bool plausible_answer(std::int64_t answers_seq, std::int64_t utime_us, const char* what);
  // The estimator rejected a sensor sample (state flags: non-finite input) for joints seq
  // answers_seq: a sensor fault, never a contact.
  void on_sensor_fault(std::int64_t answers_seq, std::int64_t utime_us, const char* what);
  // Call after every input and whenever a deadline passes, until it returns false: true (and out)
  // for each joints sample that must be answered now (budget expired, or fault-latched: at once),
  // and for the STOP on a silent joints stream (answers_seq = newest joints seq + 1).
  bool check_timeout(std::int64_t now_us, SafetyCommand& out);
  // [us, monotonic] when check_timeout will next answer a pending sample (the oldest one's wall
  // budget; 0 if one is due at once); INT64_MAX if none is pending.
  std::int64_t timeout_deadline_us() const;
  // [us, monotonic] when a silent joints stream trips (RUN / reacting, not yet fault-latched);
  // INT64_MAX otherwise. The service polls until min(timeout, silence) instead of ticking.
  std::int64_t silence_deadline_us() const;
  std::int64_t wall_budget_us() const { return wall_timeout_us_; }
  std::int64_t silence_budget_us() const { return silence_us_; }
  // This process woke late_us later than it asked (a host pause: on the realtime CPU it has the
  // top priority, so the stages there could not run either). The pipeline gets kPauseGraceUs from
  // now before a pending sample's or the joints stream's wall budget is judged, so the pause is not
  // held against the stages. Pauses longer than the joints silence budget (the robot-side
  // watchdog) are not excused. Returns whether excused.
  bool excuse_pause(std::int64_t now_us, std::int64_t late_us);
  static constexpr std::int64_t kPauseGraceUs = 2000;  // [us] ~7x the pipeline's p99 round trip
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
    // Plausibility: duplicates (of out_of_order, exact repeats of a joints sample), implausible
    // joints samples, rejected answers (wrench / state / contact), second joints stream messages,
    // restarts of the joints stream.
    std::int64_t duplicates = 0, implausible = 0, implausible_answers = 0, second_stream = 0,
                 restarts = 0;
    // Own deadline: trips on a silent joints stream, samples answered at once while
    // fault-latched, pending samples lost (more than kPending unanswered), sensor-fault trips.
    std::int64_t trips_silence = 0, answered_latched = 0, unanswered_lost = 0, trips_sensor = 0;
    std::int64_t pauses_excused = 0;  // host pauses of this process not held against the stages
  };
  const Counters& counters() const { return n_; }
  // The newest joints sample seen (-1: none yet).
  std::int64_t newest_joints_seq() const { return have_joints_ ? last_joints_seq_ : -1; }
  const StreamGuard& joints_guard() const { return guard_; }
  // "REFLEX_JOINTS: ...; answers: 2 rejected (newest: wrench answering seq 1205 utime 1205000 us,
  // newest joints seq 1204)" into buf (no allocation); the length written.
  int describe_rejections(char* buf, std::size_t n) const;
  static constexpr int kPending = 64;  // [samples] unanswered joints samples kept

 private:
  void trip(const std::string& why, std::int64_t utime_us);
  void react(const ContactInput& c);
  void fill(std::int64_t seq, std::int64_t utime_us, SafetyCommand& out);
  void advance(std::int64_t utime_us);
  int upstream_index(const std::string& service) const;
  bool answer_check(std::int64_t seq, std::int64_t utime_us, const char* what);
  void pop_pending() {
    pend_head_ = (pend_head_ + 1) % kPending;
    --pend_n_;
  }

  SafetyConfig cfg_;
  std::int64_t wall_timeout_us_;
  std::int64_t silence_us_;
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
  std::int64_t last_joints_seq_ = 0, last_joints_utime_ = 0, last_joints_arrival_us_ = 0;
  std::int64_t last_wrench_seq_ = 0, last_wrench_utime_ = 0;
  StreamGuard guard_;
  std::int64_t second_seen_ = 0;  // guard_'s second-stream count already acted on
  // Pending joints samples (FIFO in seq order, oldest at pend_head_) and the recent samples' utime
  // by seq (answers must carry their sample's utime).
  struct Pending {
    std::int64_t seq = 0, utime_us = 0, arrival_us = 0;
  };
  std::array<Pending, kPending> pend_{};
  int pend_head_ = 0, pend_n_ = 0;
  std::array<std::int64_t, kPending> recent_seq_{}, recent_utime_{};
  bool silence_due_ = false;  // the silence STOP is still to be published
  // The silence of the current joints stream has been acted on: no further deadline until a
  // sample arrives (in a contact HOLD trip() keeps the latch, and a deadline left in the past
  // would make the poll loop spin at top priority, starving the stages on its CPU).
  bool silence_tripped_ = false;
  // Newest rejected answer (for the status detail).
  const char* rej_what_ = "";
  std::int64_t rej_seq_ = 0, rej_utime_ = 0, rej_joints_seq_ = 0;
  const char* rej_why_ = "";
  WrenchInput last_wrench_{};
  std::vector<int> upstream_state_;  // per upstream service, last status state
  Counters n_;
};

}  // namespace reflex::core
