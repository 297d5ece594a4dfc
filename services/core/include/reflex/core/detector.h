// Contact detector: a fixed bank of methods run side by side on every state sample,
//   0 direct_ekf      eq. (5) with xdd from the EKF
//   1 direct_numeric  eq. (5) with xdd from the numerical baseline
//   2.. mo_k<gain>    momentum observers, eq. (3), one per gain (default 20, 100, 135, 200, 500)
// thresholds per method (contact when any |component| exceeds), contact episodes per method
// (one event per episode, describing its first exceeding sample), isolation and classification
// on each event.
//
// Event timing. The detection is the first exceeding sample k (MethodOutput::detected, and the
// wrench's exceeded flags of that very sample: the safety service reacts on those at once). The
// event itself (MethodOutput::event) is completed isolation_delay_s later: an impact excites the
// estimate's moment for a few ms (EKF angular acceleration), which misplaces the line of action at
// sample k. The event carries sample k's utime, tag (joints seq), axis and wrench, the class from
// the rise up to k, and the isolation of the strongest direct_ekf sample in [k, k + delay].
// isolation_delay_s = 0 completes the event at sample k itself.
//
// Samples that are not evaluated (DetectorInput::evaluate false): the caller knows the sample is
// no measurement of contact -- the estimator rejected its sensor sample, or the robot is braking
// on a stop the detector did not cause (the braking's acceleration step is a transient of the
// estimates, not a contact). Their wrenches are NaN (downstream: no estimate), they open no
// episode and no event, the observers restart.
// Set up once; step() never allocates.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "reflex/core/isolation.h"
#include "reflex/core/model.h"
#include "reflex/core/momentum_observer.h"
#include "reflex/core/stream_guard.h"

namespace reflex::core {

constexpr int kMaxMoGains = 8;
constexpr int kMaxMethods = 2 + kMaxMoGains;
constexpr int kMethodDirectEkf = 0;
constexpr int kMethodDirectNumeric = 1;
// [1/s] largest MO gain: a time constant of 0.1 ms, a tenth of the 1 kHz sample period (beyond
// it the observer is just the raw momentum residual).
constexpr double kMaxMoGainPerS = 1e4;
// [N, N, Nm] largest threshold component: 1e9 is the "method off" idiom of contact-free
// recordings (tests/calib/test_calib_sim.py), anything physical is far below.
constexpr double kMaxThreshold = 1e9;

struct DetectorConfig {
  // [1/s] MO bank gains K_o = k I, each in (0, kMaxMoGainPerS], at most kMaxMoGains, distinct
  // names (Table II).
  std::vector<double> mo_gains_per_s{20.0, 100.0, 135.0, 200.0, 500.0};
  // Method whose events carry `primary`; one of the bank's. The one place that names it: the
  // wrench (wrench_t.primary) and the events (contact_t.primary) tell the safety service, which
  // reacts to it and has no key of its own.
  std::string primary_method = "direct_ekf";
  // [N, N, Nm] per method; every method of the bank needs one, each component in
  // (0, kMaxThreshold].
  // Shipped defaults: see config/detector.yaml (paper sim 7.5 N / 0.5 Nm for direct_ekf,
  // Table II for the MO until derived from a contact-free sim log).
  std::map<std::string, Vec3> thresholds{
      {"direct_ekf", Vec3(7.5, 7.5, 0.5)},   {"direct_numeric", Vec3(29.0, 29.0, 2.2)},
      {"mo_k20", Vec3(13.0, 13.0, 0.8)},     {"mo_k100", Vec3(22.0, 22.0, 2.0)},
      {"mo_k135", Vec3(29.0, 29.0, 2.6)},    {"mo_k200", Vec3(43.0, 43.0, 3.8)},
      {"mo_k500", Vec3(108.0, 108.0, 9.2)}};
  // [s] a contact episode of a method ends after this long with no component exceeding,
  // (0, 10] (a new event per 10 s of contact at the least).
  double episode_clear_s = 0.2;
  // [s] a larger gap between samples restarts the MO bank, (0, 1].
  double max_dt_s = 0.05;
  // [rad/s] Coulomb sign smoothing tanh(qd / eps) of the detector's model, [0, 10]; 0 keeps the
  // robot file's value. The encoder-difference joint rates are noisy (~0.01 rad/s at 4e-4 deg, 1 kHz):
  // with a much smaller eps the modelled Coulomb torque flips sign at random near rest, which is
  // the largest contact-free error of the direct method in simulation.
  double coulomb_smoothing_radps = 0.0;
  // [s] isolation window after the detection before the contact event is complete, 0..0.05.
  double isolation_delay_s = 0.005;
  // [s] sample time after a stop the detector did not cause (the robot side or the safety
  // reporting it, see detector_node.h) during which contact is not evaluated, 0..10: covers the
  // braking (1.41 m/s at 20 m/s^2: 70 ms) and the estimates' transients at its start and end.
  double upstream_stop_window_s = 0.3;
  IsolationConfig isolation{};
  ClassifierConfig classification{};
  // Plausibility window of the REFLEX_STATE stream (stream_guard.h), used by the service.
  StreamWindow window{};
};

// The detector config's keys, once (fields.h): reading, validation, the written YAML and the
// key reference all come from this list.
template <class V>
void visit_fields(V& v, DetectorConfig& c) {
  using fields::closed;
  using fields::open_closed;
  v.field("primary_method", c.primary_method,
          {"", {}, "the primary method, one of the bank's: the safety service reacts to it (named in wrench_t / contact_t)"});
  v.field("mo_gains_per_s", c.mo_gains_per_s,
          {"1/s", open_closed(0, kMaxMoGainPerS), "momentum-observer bank, eq. (3), K_o = k I; distinct gains",
           static_cast<std::size_t>(kMaxMoGains), false, /*name_items=*/false});
  v.field("episode_clear_s", c.episode_clear_s,
          {"s", open_closed(0, 10), "all components below threshold this long ends a contact episode"});
  v.field("max_dt_s", c.max_dt_s, {"s", open_closed(0, 1), "a larger sample gap restarts the observers"});
  v.field("coulomb_smoothing_radps", c.coulomb_smoothing_radps,
          {"rad/s", closed(0, 10), "Coulomb tanh(qd / eps) of the detector's model; 0: the robot file's"});
  v.field("isolation_delay_s", c.isolation_delay_s,
          {"s", closed(0, 0.05), "isolation window after a detection before its contact event is complete"});
  v.field("upstream_stop_window_s", c.upstream_stop_window_s,
          {"s", closed(0, 10), "contact not evaluated this long after a stop the detector did not cause"});
  v.group("window", "plausibility of the REFLEX_STATE stream", [&](V& g) { visit_fields(g, c.window); });
  v.field("thresholds", c.thresholds,
          {"N, N, Nm", open_closed(0, kMaxThreshold),
           "per method [fx, fy, mz]; contact when any |component| exceeds; every method of the bank needs one"});
  v.group("isolation", "", [&](V& g) { visit_fields(g, c.isolation); });
  v.group("classification", "", [&](V& g) { visit_fields(g, c.classification); });
}

// "mo_k20" for 20, "mo_k12.5" for 12.5.
std::string mo_method_name(double gain_per_s);
// Whether a detector bank can produce `name`: direct_ekf, direct_numeric, or mo_method_name(k)
// of a gain k in (0, kMaxMoGainPerS], written as mo_method_name writes it ("mo_k135", not
// "mo_k135.0"). Which gains a detector runs is in its own config (validate_detector_config).
bool is_method_name(const std::string& name);
// All method names of the bank in index order.
std::vector<std::string> method_names(const DetectorConfig& cfg);
// Throws std::invalid_argument naming the key, the expected and the actual value.
void validate_detector_config(const DetectorConfig& cfg);
// Full YAML text of a detector config (the format config/detector.yaml uses); core stays
// yaml-free, the service writes it with reflex::config::write_file_atomic.
std::string detector_config_yaml(const DetectorConfig& cfg, const std::string& comment = "");

struct DetectorInput {
  std::int64_t utime_us = 0;  // [us] sample time
  Vec3 x_E = Vec3::Zero();        // [m, m, rad] from forward kinematics
  Vec3 xd_E = Vec3::Zero();       // [m/s, m/s, rad/s] from differential kinematics
  Vec3 xdd_ekf = Vec3::Zero();    // [m/s^2, m/s^2, rad/s^2]
  Vec3 xdd_numeric = Vec3::Zero();
  Vec3 tau_m_Nm = Vec3::Zero();   // [Nm] motor torques, joint side
  std::int64_t tag = 0;           // caller's id of the sample (the joints seq), echoed in events
  bool evaluate = true;           // false: not a contact measurement (see above)
};

struct MethodOutput {
  Vec3 wrench = Vec3::Zero();      // [N, N, Nm] F^_ext,x
  Vec3 threshold = Vec3::Zero();   // [N, N, Nm]
  std::array<bool, 3> exceeded{};  // |wrench[i]| > threshold[i]
  int axis = -1;                   // first exceeding axis or -1
  bool detected = false;           // first exceeding sample of a contact episode (sample k)
  bool in_episode = false;
  // Contact event complete this sample (isolation_delay_s after the detection); then:
  bool event = false;
  std::int64_t event_utime_us = 0;     // [us] sample k
  std::int64_t event_tag = 0;          // DetectorInput::tag of sample k
  int event_axis = 0;                  // first exceeding axis at sample k
  Vec3 event_wrench = Vec3::Zero();    // [N, N, Nm] estimate at sample k
  Vec3 event_xd_E = Vec3::Zero();      // [m/s, m/s, rad/s] platform velocity at sample k (input)
  IsolationResult isolation{};         // strongest direct_ekf sample of the window
  ClassResult classification{};        // rise up to sample k
};

enum class DetectorStatus : int {
  kOk = 0,
  kNonFinite = 1,   // input had NaN/Inf: wrenches NaN, no events, MO bank restarted
  kKinematics = 2,  // pose not reachable: wrenches NaN, no events, MO bank restarted
  kTimeOrder = 3,   // utime not increasing: sample ignored, outputs unchanged
  kNotEvaluated = 4,  // DetectorInput::evaluate false: wrenches NaN, no events, MO bank restarted
};

struct DetectorOutput {
  DetectorStatus status = DetectorStatus::kOk;
  int n_methods = 0;
  std::array<MethodOutput, kMaxMethods> m{};
  int n_events = 0;               // methods with event == true this sample
  int n_detected = 0;             // methods with detected == true this sample
};

class Detector {
 public:
  // cfg must pass validate_detector_config (checked again here: throws std::invalid_argument).
  // The detector keeps its own copy of the model (with cfg.coulomb_smoothing_radps applied).
  Detector(const Model& model, const DetectorConfig& cfg);
  Detector(const Detector&) = delete;
  Detector& operator=(const Detector&) = delete;

  int num_methods() const { return n_methods_; }
  const std::string& method_name(int i) const { return names_[i]; }
  int method_index(const std::string& name) const;  // -1 if absent
  int primary_index() const { return primary_; }
  const DetectorConfig& config() const { return cfg_; }

  // One state sample. Writes out (preallocated by the caller). No allocation, no exceptions.
  DetectorStatus step(const DetectorInput& in, DetectorOutput& out);
  // Forget history (episodes, observers, classifier).
  void reset();

  const Workspace& workspace() const { return ws_; }
  const Model& model() const { return model_; }

 private:
  Model model_;
  DetectorConfig cfg_;
  int n_methods_ = 0;
  int primary_ = 0;
  std::vector<std::string> names_;
  std::array<Vec3, kMaxMethods> thr_{};
  std::array<MomentumObserver, kMaxMoGains> mo_{};
  std::array<bool, kMaxMethods> in_episode_{};
  std::array<double, kMaxMethods> last_exceed_s_{};
  std::array<bool, kMaxMethods> pending_{};      // detection waiting for its isolation window
  std::array<double, kMaxMethods> pending_t_s_{};
  std::array<double, kMaxMethods> pending_best_{};  // weighted |F| of the best window sample
  std::array<MethodOutput, kMaxMethods> pending_out_{};
  Vec3 iso_weight_ = Vec3::Ones();  // 1 / isolation noise
  Isolator isolator_;
  ContactClassifier classifier_;
  Workspace ws_;
  bool have_time_ = false;
  std::int64_t last_utime_us_ = 0;
};

}  // namespace reflex::core
