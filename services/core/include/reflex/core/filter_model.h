// State-space model shared by the platform filters, the EKF (ekf.h) and the UKF (ukf.h): paper
// Sec. III-B, eqs. 6-9, with IMU bias states beyond the paper.
//
// State (NX = 9, the paper):  [x_E (3), xd_E (3), xdd_E (3)]           in world frame 0
//       (NX = 15, beyond it): [..., b_acc_S (3), b_gyro_S (3)]          IMU biases, sensor frame S
// Output (up to 9 rows):      [x_E (3), (S)omega (3), (S)a_S (3)]        eq. (7)
//
// The transition (eq. 6) is linear, so both filters predict with the same exact A P A^T + Q;
// they differ only in how the measurement update treats the nonlinear output model g(x), which
// is written once (output() here, the IMU part in imu_model.h). FilterModel<9> and
// FilterModel<15> are instantiated in filter_model.cpp; no call after construction allocates.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

#include "reflex/core/fields.h"
#include "reflex/core/robot_config.h"

namespace reflex::core {

using Vec6 = Eigen::Matrix<double, 6, 1>;

// Which filter estimates xdd_E (state_t.filter_kind carries the same numbers).
enum class FilterKind : int { kEkf = 0, kUkf = 1 };
// "ekf" / "ukf" (the config's ekf.kind values).
const char* filter_kind_name(FilterKind k);
// Parses "ekf" / "ukf"; false (out unchanged) for anything else.
bool parse_filter_kind(const std::string& name, FilterKind& out);

// Filter tuning (the estimator config's `ekf:` section, for either filter kind). Defaults are
// the paper's (eq. 11, P0 = 0.1 I); bias states off. Q and R are per-sample (discrete)
// covariances, as in the paper.
struct EkfConfig {
  // Ranges as the estimator's config reader checks them (variances at most 1e10).
  FilterKind kind = FilterKind::kEkf;          // ekf (paper, Algorithm 1) | ukf (ukf.h)
  double sample_time_s = 1e-3;                 // [s] T of eq. (6), [1e-5, 1]
  double p0 = 0.1;                             // [SI^2] initial variance of x, xd, xdd (P0 = p0 I), (0, 1e10]
  Vec3 q_pose{0.1e-1, 0.1e-1, 0.1e-1};         // [m^2, m^2, rad^2] process noise on x_E, [0, 1e10]
  Vec3 q_vel{1e1, 1e1, 1e1};                   // [(m/s)^2, .., (rad/s)^2] on xd_E, [0, 1e10]
  Vec3 q_acc{1e5, 1e5, 1e5};                   // [(m/s^2)^2, .., (rad/s^2)^2] on xdd_E, [0, 1e10]
  Vec3 r_pose{1.2e-1, 1.2e-1, 1.2e-1};         // [m^2, m^2, rad^2] FK pose measurement, (0, 1e10]
  Vec3 r_gyro{1.6e-3, 1.6e-3, 1.6e-3};         // [(rad/s)^2] gyroscope, (0, 1e10]
  Vec3 r_acc{7e-2, 7e-2, 7e-2};                // [(m/s^2)^2] accelerometer, (0, 1e10]

  // Beyond the paper: accelerometer and gyroscope bias as random walks (NX = 15).
  bool bias_states = false;                    // off reproduces the paper
  double p0_bias_acc = 0.16;                   // [(m/s^2)^2] initial variance, (0.04 g)^2 ~ 0.154, (0, 1e3]
  double p0_bias_gyro = 2.8e-3;                // [(rad/s)^2] initial variance, (3 deg/s)^2 ~ 2.74e-3, (0, 1e3]
  double q_bias_acc = 1e-9;                    // [(m/s^2)^2] random-walk variance per sample, [0, 1]
  double q_bias_gyro = 1e-11;                  // [(rad/s)^2] random-walk variance per sample, [0, 1]

  // EKF covariance update: Joseph form (robust, keeps P symmetric positive semi-definite) or the
  // short form of Algorithm 1 line 7 followed by symmetrisation. (The UKF always uses
  // P - K S K^T, symmetrised.)
  bool joseph_form = true;

  // UKF only: scaled unscented transform (Wan / van der Merwe). Sigma points x and
  // x +- sqrt(NX + lambda) L_j (P = L L^T), lambda = alpha^2 (NX + kappa) - NX; weights
  // Wm0 = lambda / (NX + lambda), Wc0 = Wm0 + 1 - alpha^2 + beta, Wi = 1 / (2 (NX + lambda)).
  // The defaults (alpha 1, kappa 0: lambda = 0, spread sqrt(NX) sigma, Wm0 = 0, Wc0 = beta) keep
  // every weight >= 0, so the transformed covariance is positive semi-definite by construction;
  // a small alpha (1e-3) moves the points towards the mean and makes Wm0, Wc0 large and negative.
  double ukf_alpha = 1.0;                      // [-] spread of the sigma points, [1e-4, 1]
  double ukf_beta = 2.0;                       // [-] prior knowledge of the distribution (2: Gaussian), [0, 10]
  double ukf_kappa = 0.0;                      // [-] secondary scaling, [0, 100]

  // Local observability (paper III-B): Kalman rank criterion of (A, C_k) every this many
  // samples (>= 1); rank threshold on sigma_min / sigma_max of the normalised observability
  // matrix (numerical rank of a matrix with ~1e2 rows: ~1e-14; 1e-12 leaves margin).
  int observability_period = 10;               // [samples], [1, 1e6]
  double observability_tol = 1e-12;            // [-] sigma_min / sigma_max threshold, in (0, 1)
};

// The keys of the estimator config's `ekf:` block (fields.h).
template <class V>
void visit_fields(V& v, EkfConfig& c) {
  using fields::closed;
  using fields::open_closed;
  constexpr double kMaxVariance = 1e10;  // [SI^2] P stays well conditioned (q_acc's default is 1e5)
  v.choice("kind", c.kind, {{"ekf", FilterKind::kEkf}, {"ukf", FilterKind::kUkf}},
           {"", {}, "ekf (paper, Algorithm 1) or ukf (sigma-point update, same model)"});
  v.field("sample_time_s", c.sample_time_s, {"s", closed(1e-5, 1), "T of eq. (6); equal to the bridge's sample period"});
  v.field("p0", c.p0, {"SI^2", open_closed(0, kMaxVariance), "P0 = p0 I for x, xd, xdd"});
  v.field("q_pose", c.q_pose, {"m^2, m^2, rad^2", closed(0, kMaxVariance), "process noise on x_E per sample"});
  v.field("q_vel", c.q_vel, {"(m/s)^2, .., (rad/s)^2", closed(0, kMaxVariance), "process noise on xd_E per sample"});
  v.field("q_acc", c.q_acc, {"(m/s^2)^2, .., (rad/s^2)^2", closed(0, kMaxVariance), "process noise on xdd_E per sample"});
  v.field("r_pose", c.r_pose, {"m^2, m^2, rad^2", open_closed(0, kMaxVariance), "FK pose measurement noise"});
  v.field("r_gyro", c.r_gyro, {"(rad/s)^2", open_closed(0, kMaxVariance), "gyroscope noise"});
  v.field("r_acc", c.r_acc, {"(m/s^2)^2", open_closed(0, kMaxVariance), "accelerometer noise"});
  v.field("bias_states", c.bias_states, {"", {}, "accelerometer and gyroscope bias states (15 states); off: the paper's 9"});
  v.field("p0_bias_acc", c.p0_bias_acc, {"(m/s^2)^2", open_closed(0, 1e3), "initial accelerometer-bias variance"});
  v.field("p0_bias_gyro", c.p0_bias_gyro, {"(rad/s)^2", open_closed(0, 1e3), "initial gyroscope-bias variance"});
  v.field("q_bias_acc", c.q_bias_acc, {"(m/s^2)^2", closed(0, 1), "accelerometer-bias random walk per sample"});
  v.field("q_bias_gyro", c.q_bias_gyro, {"(rad/s)^2", closed(0, 1), "gyroscope-bias random walk per sample"});
  v.field("joseph_form", c.joseph_form, {"", {}, "Joseph covariance update (else Algorithm 1 line 7 + symmetrise)"});
  v.field("ukf_alpha", c.ukf_alpha, {"-", closed(1e-4, 1), "UKF: spread of the sigma points"});
  v.field("ukf_beta", c.ukf_beta, {"-", closed(0, 10), "UKF: prior knowledge of the distribution (2: Gaussian)"});
  v.field("ukf_kappa", c.ukf_kappa, {"-", closed(0, 100), "UKF: secondary scaling"});
  v.field("observability_period", c.observability_period, {"samples", closed(1, 1e6), "Kalman rank criterion every N samples"});
  v.field("observability_tol", c.observability_tol, {"-", closed(1e-300, 1), "sigma_min / sigma_max threshold of the normalised O"});
}

// Indices into the state vector.
namespace ekf_index {
constexpr int kPose = 0, kVel = 3, kAcc = 6, kBiasAcc = 9, kBiasGyro = 12;
}
// Indices into the output vector.
namespace ekf_output {
constexpr int kPose = 0, kGyro = 3, kAcc = 6, kNumOutputs = 9;
}

// One measurement: any of the blocks may be missing (FK failed, no IMU sample for this time).
struct EkfMeasurement {
  bool has_pose = false;
  bool has_imu = false;
  Vec3 x_E{Vec3::Zero()};          // [m, m, rad] forward kinematics
  Vec3 omega_S_radps{Vec3::Zero()};// [rad/s] gyroscope, frame S
  Vec3 f_S_mps2{Vec3::Zero()};     // [m/s^2] accelerometer specific force, frame S
};

// Filter state: mean and covariance, state order of ekf_index.
template <int NX>
struct FilterState {
  Eigen::Matrix<double, NX, 1> x = Eigen::Matrix<double, NX, 1>::Zero();
  Eigen::Matrix<double, NX, NX> P = Eigen::Matrix<double, NX, NX>::Identity();
};

// Calls f(rows, y) with the output rows present in m (std::array<int, 9 | 3 | 6>) and the
// measurement vector y (absent blocks zero); false if nothing was measured.
template <class F>
bool with_measured_rows(const EkfMeasurement& m, F&& f) {
  Eigen::Matrix<double, ekf_output::kNumOutputs, 1> y;
  y.template segment<3>(ekf_output::kPose) = m.x_E;
  y.template segment<3>(ekf_output::kGyro) = m.omega_S_radps;
  y.template segment<3>(ekf_output::kAcc) = m.f_S_mps2;
  if (m.has_pose && m.has_imu) {
    static constexpr std::array<int, 9> rows{0, 1, 2, 3, 4, 5, 6, 7, 8};
    return f(rows, y);
  }
  if (m.has_pose) {
    static constexpr std::array<int, 3> rows{0, 1, 2};
    return f(rows, y);
  }
  if (m.has_imu) {
    static constexpr std::array<int, 6> rows{3, 4, 5, 6, 7, 8};
    return f(rows, y);
  }
  return false;
}

template <int NX>
class FilterModel {
  static_assert(NX == 9 || NX == 15, "filter: 9 states (paper) or 15 (with IMU biases)");

 public:
  static constexpr int kStates = NX;
  static constexpr bool kBias = (NX == 15);
  static constexpr int kNy = ekf_output::kNumOutputs;
  using VecX = Eigen::Matrix<double, NX, 1>;
  using MatX = Eigen::Matrix<double, NX, NX>;
  using VecY = Eigen::Matrix<double, kNy, 1>;
  using MatYX = Eigen::Matrix<double, kNy, NX>;
  using State = FilterState<NX>;

  // mounting: (E)p_S and the Euler angles of S relative to E; g_0: gravity in world frame.
  FilterModel(const EkfConfig& cfg, const ImuMountingConfig& mounting, const Vec3& g_0_mps2);

  // x = [x_E, xd_E, 0, (0, 0)], P = P0.
  void init(const Vec3& x_E, const Vec3& xd_E, State& s) const;
  // Process update (Algorithm 1 lines 1-3), n_steps times (n_steps > 1 predicts through a gap).
  // Exact for the linear eq. (6): the EKF's linearisation and the UKF's unscented transform of
  // a linear map both give exactly A x and A P A^T + Q.
  void predict(State& s, int n_steps = 1) const;

  // Output model g(x), eq. (7), with the biases added when NX = 15.
  void output(const VecX& x, VecY& y) const;
  // Analytic output Jacobian C = dg/dx (Algorithm 1 line 5).
  void output_jacobian(const VecX& x, MatYX& C) const;

  // Kalman rank criterion of (A, C(x)) (paper III-B): observability matrix O = [C; CA; ...;
  // C A^(NX-1)] with rows scaled by R^-1/2 and states scaled to one sample period. Returns
  // sigma_min / sigma_max of that matrix; observable = (ratio > cfg.observability_tol).
  double observability(const VecX& x, bool& observable) const;

  const MatX& transition() const { return A_; }
  const MatX& process_noise() const { return Q_; }
  const VecY& measurement_noise() const { return R_; }  // diagonal of R
  const EkfConfig& config() const { return cfg_; }

 private:
  EkfConfig cfg_;
  MatX A_;
  MatX Q_;
  MatX P0_;
  VecY R_;                   // diagonal of R_ekf
  Mat3 R_S_E_;               // S_R_E (constant mounting rotation)
  Vec3 p_S_E_m_;             // (E)p_S
  Vec3 g_0_mps2_;
};

extern template class FilterModel<9>;
extern template class FilterModel<15>;

}  // namespace reflex::core
