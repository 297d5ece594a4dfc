// Platform state estimator of the estimator service (paper III-A/III-B), without any I/O:
// forward and differential kinematics give x_E and xd_E (published as they are, paper III-A),
// the EKF (ekf.h) or the UKF (ukf.h) on the same model (config ekf.kind) gives xdd_E, the
// numerical baseline (numeric_diff.h) gives xdd_numeric.
//
// Pairing and transport delay. IMU and joint samples are paired by utime (the measurement time),
// never by arrival. An IMU sample may arrive after its joint sample (the bench's IMU is 3-4 ms
// late). The estimator keeps a ring of the last `history_samples` joint samples with their
// measurements and the filter posterior after each; an IMU sample for an already processed
// joint sample is attached to that slot and, when the next joint sample is processed, the
// filter is re-run from that slot to the newest (re-filtering, exact for a linear prediction and
// the same EKF linearisation or UKF sigma points as in-order processing). So the estimate for the newest joint
// sample is published on time, as soon as its joint sample arrives, never waiting for the IMU;
// it holds all IMU information that has arrived. Cost: (delay + 1) filter steps per sample.
// The alternative, an out-of-sequence measurement update, would be cheaper but approximate for
// the EKF; at 1 kHz with a 3-4 ms delay re-filtering fits the budget, so it was chosen.
//
// Per-sample calls (add_imu, process_joints) do not allocate.
#pragma once

#include <array>
#include <cstdint>

#include "reflex/core/ekf.h"
#include "reflex/core/model.h"
#include "reflex/core/numeric_diff.h"
#include "reflex/core/ukf.h"

namespace reflex::core {

// [samples] longest re-filter window (Estimator::kMaxHistory).
constexpr int kMaxEstimatorHistory = 64;

struct EstimatorConfig {
  EkfConfig ekf{};
  NumericDiffConfig numeric{};
  FkOptions fk{};
  // [ms] expected IMU transport delay (0 in the default sim, 3-4 on the bench): an estimate
  // counts as IMU-fresh if an IMU sample no older than this (plus the pairing tolerance) has
  // been fused. The fusion itself needs no delay value: it pairs by utime. [0, 1000].
  double imu_delay_ms = 0.0;
  // [samples] re-filter window: IMU samples up to history_samples - 2 joint samples late are
  // still fused. 2 .. kMaxHistory.
  int history_samples = 16;
  // [us] an IMU sample pairs with the joint sample whose utime is within this, (0, 1e6].
  double imu_pair_tolerance_us = 500.0;
  // [ms] sample-time age of the newest fused IMU sample beyond which the estimate is stale, (0, 1e4].
  double imu_stale_ms = 20.0;
  // [samples] seq/utime gaps up to this are predicted through; longer ones re-initialise, [1, 1e9].
  int max_gap_samples = 200;
};

// The estimator's keys (fields.h), as the config file groups them: ekf, numeric, fk, pairing.
template <class V>
void visit_fields(V& v, EstimatorConfig& c) {
  using fields::closed;
  using fields::open_closed;
  v.group("ekf", "", [&](V& g) { visit_fields(g, c.ekf); });
  v.group("numeric", "", [&](V& g) {
    g.field("cutoff_hz", c.numeric.cutoff_hz, {"Hz", closed(1e-3, 1e6), "baseline low-pass (paper IV-C); below 0.49 / ekf.sample_time_s"});
  });
  v.group("fk", "", [&](V& g) {
    g.field("max_iterations", c.fk.max_iterations, {"", closed(1, 1000), "Newton-Raphson cap"});
    g.field("tolerance", c.fk.tolerance, {"m^2", open_closed(0, 1e-3), "loop-closure residual"});
  });
  v.group("pairing", "", [&](V& g) {
    g.field("imu_delay_ms", c.imu_delay_ms, {"ms", closed(0, 1000), "expected IMU transport delay (bench 3-4): freshness only"});
    g.field("history_samples", c.history_samples,
            {"samples", closed(2, kMaxEstimatorHistory), "re-filter window for late IMU samples; >= imu_delay_ms / sample time + 2"});
    g.field("imu_pair_tolerance_us", c.imu_pair_tolerance_us, {"us", open_closed(0, 1e6), "IMU pairs with the joint sample within this utime distance"});
    g.field("imu_stale_ms", c.imu_stale_ms, {"ms", open_closed(0, 1e4), "newest fused IMU older than this (sample time): stale"});
    g.field("max_gap_samples", c.max_gap_samples, {"samples", closed(1, 1e9), "longer seq/utime gaps re-initialise the filter"});
  });
}

struct JointSample {
  std::int64_t utime_us = 0;  // [us] sample time
  std::int64_t seq = 0;
  Vec3 q_a_rad{Vec3::Zero()};      // [rad] active joints
  Vec3 qd_a_radps{Vec3::Zero()};   // [rad/s]
  Vec3 tau_m_Nm{Vec3::Zero()};     // [Nm] passed through
};

struct ImuSample {
  std::int64_t utime_us = 0;  // [us] measurement time (before transport delay)
  std::int64_t seq = 0;
  Vec3 f_S_mps2{Vec3::Zero()};       // [m/s^2] specific force, frame S
  Vec3 omega_S_radps{Vec3::Zero()};  // [rad/s] frame S
};

// Flag bits of state_t.flags.
constexpr int kFlagStale = 1 << 0;      // no IMU within imu_stale_ms (after a start-up grace of
                                        // the same length), or sample out of order
constexpr int kFlagNonFinite = 1 << 1;  // a non-finite input was rejected since the last estimate
constexpr int kFlagSeqGap = 1 << 2;     // joint samples were missing before this one

constexpr int kMaxEkfStates = 15;

struct StateEstimate {
  std::int64_t utime_us = 0;
  std::int64_t answers_seq = -1;
  std::int64_t imu_seq = -1;           // newest IMU sample fused (-1: none)
  Vec3 x_E{Vec3::Zero()};              // [m, m, rad] forward kinematics
  Vec3 xd_E{Vec3::Zero()};             // [m/s, m/s, rad/s] differential kinematics
  Vec3 xdd_ekf{Vec3::Zero()};          // [m/s^2, m/s^2, rad/s^2] the filter (EKF or UKF: filter_kind)
  Vec3 xdd_numeric{Vec3::Zero()};      // [m/s^2, m/s^2, rad/s^2] baseline
  Vec3 tau_m_Nm{Vec3::Zero()};         // [Nm] of the answered joint sample
  Vec6 bias{Vec6::Zero()};             // [m/s^2 (3), rad/s (3)] b_acc_S, b_gyro_S (0 without)
  FilterKind filter_kind = FilterKind::kEkf;  // which filter produced xdd_ekf, p_diag, bias
  int n_states = 9;
  std::array<double, kMaxEkfStates> p_diag{};  // first n_states valid
  int fk_status = 0;                   // FkStatus
  bool filter_valid = false;           // the filter has been initialised
  bool observable = false;
  double obs_min_sv = 0.0;
  bool imu_fresh = false;
  int flags = 0;
};

struct EstimatorCounters {
  std::int64_t samples = 0;        // joint samples accepted
  std::int64_t imu_samples = 0;    // IMU samples accepted (finite)
  std::int64_t imu_fused = 0;      // IMU samples paired and fused
  std::int64_t seq_gaps = 0;       // missing joint samples (sum of seq jumps - 1)
  std::int64_t nonfinite = 0;      // joint or IMU samples rejected for NaN/Inf
  std::int64_t stale = 0;          // joint samples out of order / duplicate, IMU too late
  std::int64_t imu_unpaired = 0;   // IMU samples with no joint sample at their utime
  std::int64_t fk_failures = 0;    // FK not converged / kinematics failed
  std::int64_t ekf_rejected = 0;   // measurement updates refused (innovation covariance)
  std::int64_t reinit = 0;         // filter (re-)initialisations
  std::int64_t refilter_steps = 0; // filter steps re-run for late IMU samples
  // IMU stream gaps (seq jumps of arriving finite IMU samples; the filter predicts through them
  // on the kinematics alone, or goes stale beyond imu_stale_ms):
  std::int64_t imu_seq_gaps = 0;   // missing IMU samples (sum of seq jumps - 1)
  std::int64_t imu_gap_events = 0; // number of jumps
  std::int64_t imu_gap_max = 0;    // longest jump [samples missing]
};

class Estimator {
 public:
  static constexpr int kMaxHistory = kMaxEstimatorHistory;
  static constexpr int kMaxPending = 32;
  enum class ImuResult { kPending, kAttached, kNonFinite, kTooLate, kUnpaired, kDuplicate };

  // robot: validated robot config (geometry, IMU mounting, gravity); cfg validated by the caller.
  Estimator(const RobotConfig& robot, const EstimatorConfig& cfg);

  ImuResult add_imu(const ImuSample& s);
  // Always fills out: on a rejected sample (non-finite, out of order) with the last good estimate,
  // this sample's utime/seq/tau and the flags. Returns false if the sample was rejected.
  // The Kalman rank test (every observability_period samples, ~55 us with 15 states) is not done
  // here but in evaluate_observability(): out carries the newest result, at most
  // observability_period samples old.
  bool process_joints(const JointSample& s, StateEstimate& out);
  // Runs a due observability test on the newest posterior. Call it after the estimate is sent, so
  // the test is off the answer's path; if it is not called, the next process_joints runs it first.
  void evaluate_observability();
  // Forget the streams (history, pending IMU samples, filter): the next joint sample starts anew,
  // as after construction (a producer restart). Counters are kept. No allocation.
  void reset();

  const EstimatorCounters& counters() const { return counters_; }
  const EstimatorConfig& config() const { return cfg_; }
  const Model& model() const { return model_; }
  int n_states() const { return cfg_.ekf.bias_states ? 15 : 9; }
  FilterKind filter_kind() const { return cfg_.ekf.kind; }

 private:
  struct Slot {
    std::int64_t utime_us = 0;
    int n_steps = 1;          // predictions from the previous slot
    bool reinit = false;      // initialise the filter here
    EkfMeasurement meas{};
    Vec3 xd_E{Vec3::Zero()};  // [m/s, m/s, rad/s] differential kinematics (filter start)
    std::int64_t imu_seq = -1;
  };
  // The filter of one state dimension and its posterior history. EKF and UKF share the model
  // and the state type, so one history serves either; cfg.ekf.kind picks the update.
  template <int NX>
  struct Filter {
    Ekf<NX> ekf;
    Ukf<NX> ukf;
    bool unscented;
    std::array<FilterState<NX>, kMaxHistory> post{};
    std::array<bool, kMaxHistory> valid{};
    Filter(const EkfConfig& c, const ImuMountingConfig& m, const Vec3& g)
        : ekf(c, m, g), ukf(c, m, g), unscented(c.kind == FilterKind::kUkf) {}
    const FilterModel<NX>& model() const { return ekf.model(); }
    bool update(FilterState<NX>& s, const EkfMeasurement& m) const {
      return unscented ? ukf.update(s, m) : ekf.update(s, m);
    }
  };

  int phys(int age) const { return (head_ - age + 2 * hist_) % hist_; }
  template <int NX>
  void refilter(Filter<NX>& f, int from_age);
  template <int NX>
  void fill_filter_output(Filter<NX>& f, StateEstimate& out);
  template <int NX>
  void observability(const Filter<NX>& f);
  void attach(int age, const ImuSample& s);

  EstimatorConfig cfg_;
  Model model_;
  Workspace ws_;
  NumericAccel numeric_;
  Filter<9> f9_;
  Filter<15> f15_;
  int hist_ = 16;
  std::int64_t T_us_ = 1000;

  std::array<Slot, kMaxHistory> slots_{};
  int head_ = 0;       // physical index of the newest slot
  int count_ = 0;      // slots in use
  int dirty_age_ = -1; // oldest slot whose posterior must be recomputed (-1: none)

  std::array<ImuSample, kMaxPending> pending_{};
  int n_pending_ = 0;

  bool have_last_ = false;
  std::int64_t last_utime_ = 0, last_seq_ = 0;
  Vec3 x_seed_{Vec3::Zero()};
  std::int64_t newest_imu_utime_ = INT64_MIN;
  std::int64_t first_utime_ = INT64_MIN;  // [us] first accepted joint sample
  std::int64_t newest_imu_seq_ = -1;
  std::int64_t max_imu_seq_in_ = -1;  // newest IMU seq received (gap counting)
  int sticky_flags_ = 0;
  std::int64_t obs_counter_ = 0;
  bool obs_due_ = false;  // the newest posterior waits for its observability test
  bool last_observable_ = false;
  double last_obs_sv_ = 0.0;
  StateEstimate last_good_{};
  EstimatorCounters counters_{};
};

}  // namespace reflex::core
