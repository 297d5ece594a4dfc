// UKF unit tests (core/ukf.h; beside test_ekf, with the rest of core's tests):
// weights, the sigma-point transform against the EKF where the output model is linear
// (identical within 1e-9), the second-order mean the EKF misses, convergence, non-finite and
// non-positive-definite input.
#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <catch2/catch.hpp>

#include "filter_convergence.h"
#include "reflex/core/ekf.h"
#include "reflex/core/ukf.h"

using namespace reflex::core;

namespace {
const Vec3 kG(0.0, 0.0, -9.81);

using test::mounting;

using test::bias_profile;

// A random symmetric positive definite P (eigenvalues spread over `decades`) and state x.
template <int NX>
FilterState<NX> random_state(std::mt19937& rng, double decades) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  using MatX = Eigen::Matrix<double, NX, NX>;
  MatX M;
  for (int i = 0; i < NX * NX; ++i) M.data()[i] = u(rng);
  const Eigen::HouseholderQR<MatX> qr(M);
  const MatX Qo = qr.householderQ();
  Eigen::Matrix<double, NX, 1> ev;
  for (int i = 0; i < NX; ++i) ev[i] = std::pow(10.0, decades * (0.5 * u(rng) - 0.5));
  FilterState<NX> s;
  s.P = Qo * ev.asDiagonal() * Qo.transpose();
  s.P = 0.5 * (s.P + s.P.transpose()).eval();
  for (int i = 0; i < NX; ++i) s.x[i] = u(rng);
  return s;
}

double rel(double err, double scale) { return err / (1.0 + scale); }

template <int NX>
void pose_update_equals_ekf(const EkfConfig& cfg, unsigned seed) {
  const ImuMountingConfig m = mounting(Vec3(0.05, -0.03, -0.1), Vec3(2.8, -5.2, 2.3));
  Ekf<NX> ekf(cfg, m, kG);
  Ukf<NX> ukf(cfg, m, kG);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    FilterState<NX> a = random_state<NX>(rng, 6.0), b = a;
    EkfMeasurement meas;
    meas.has_pose = true;
    meas.x_E = a.x.template head<3>() + Vec3(u(rng), u(rng), u(rng));
    REQUIRE(ekf.update(a, meas));
    REQUIRE(ukf.update(b, meas));
    INFO("NX " << NX << " trial " << trial << " alpha " << cfg.ukf_alpha);
    CHECK(rel((a.x - b.x).norm(), a.x.norm()) < 1e-9);
    CHECK(rel((a.P - b.P).norm(), a.P.norm()) < 1e-9);
  }
}

template <int NX>
void moments_of_linear_rows(unsigned seed) {
  // Pose rows: g = C x with C = [I 0 ...]. The transform must give C x, C P C^T, P C^T.
  EkfConfig cfg;
  Ukf<NX> ukf(cfg, mounting(Vec3(0.05, -0.03, -0.1), Vec3(2.8, -5.2, 2.3)), kG);
  std::mt19937 rng(seed);
  const FilterState<NX> s = random_state<NX>(rng, 4.0);
  typename Ukf<NX>::VecY y;
  typename Ukf<NX>::MatY Pyy;
  typename Ukf<NX>::MatXY Pxy;
  REQUIRE(ukf.output_moments(s, y, Pyy, Pxy));
  CHECK((y.template head<3>() - s.x.template head<3>()).norm() < 1e-12);
  CHECK((Pyy.template topLeftCorner<3, 3>() - s.P.template topLeftCorner<3, 3>()).norm() <
        1e-12 * s.P.norm());
  CHECK((Pxy.template leftCols<3>() - s.P.template leftCols<3>()).norm() < 1e-12 * s.P.norm());
}

template <int NX>
void converge() {
  // test_ekf's constant-acceleration case: noise-free outputs of the same model, the filter
  // starts at rest from a wrong pose and must lock on, to the EKF's tolerances. With the bias
  // profile's Q/R for both dimensions: under the paper's Q (velocity random walk of 10 (rad/s)^2
  // and yaw of 0.01 rad^2 per sample) the sigma points take those variances at their word, and
  // the predicted accelerometer mean carries (var w) p and E[cos phi] terms (0.5 m/s^2 at this
  // 6 cm lever arm) that noise-free data do not have: the estimate settles 0.7 m/s^2 off.
  // (The EKF drops those second-order terms.) Even here the fixed point is not the exact state
  // (the EKF's, to 1e-11 for 9 states) but off by the terms of the remaining P: 3e-5 m/s^2.
  const EkfConfig cfg = bias_profile();
  const ImuMountingConfig m = mounting(Vec3(0.05, -0.03, -0.1), Vec3(2.8, -5.2, 2.3));
  const Ukf<NX> ukf(cfg, m, kG);
  test::check_constant_acceleration_convergence(ukf, NX == 9 ? 1e-4 : 1e-2);
}

template <int NX>
bool identical(const FilterState<NX>& a, const FilterState<NX>& b) {
  return a.x == b.x && a.P == b.P;
}

template <int NX>
void rejects_bad_input() {
  Ukf<NX> ukf({}, mounting(Vec3(0.05, -0.03, -0.1), Vec3(2.8, -5.2, 2.3)), kG);
  FilterState<NX> st;
  ukf.init(Vec3(0.1, 0.0, 0.1), Vec3(0.2, 0.1, 0.3), st);
  ukf.predict(st);
  EkfMeasurement good;
  good.has_pose = good.has_imu = true;
  good.x_E = Vec3(0.1, 0.0, 0.1);
  good.omega_S_radps = Vec3(0, 0, 0.3);
  good.f_S_mps2 = Vec3(0.5, 0.2, 9.8);
  const FilterState<NX> before = st;
  // Each measured component non-finite in turn: refused, state bit for bit unchanged.
  for (int block = 0; block < 3; ++block) {
    for (int i = 0; i < 3; ++i) {
      for (double bad : {std::nan(""), double(INFINITY), -double(INFINITY)}) {
        EkfMeasurement m = good;
        (block == 0 ? m.x_E : block == 1 ? m.omega_S_radps : m.f_S_mps2)[i] = bad;
        INFO("block " << block << " component " << i << " value " << bad);
        CHECK_FALSE(ukf.update(st, m));
        CHECK(identical(st, before));
      }
    }
  }
  // A non-finite value in a block that is not measured is not looked at.
  EkfMeasurement pose_only = good;
  pose_only.has_imu = false;
  pose_only.f_S_mps2[0] = std::nan("");
  FilterState<NX> s2 = st;
  CHECK(ukf.update(s2, pose_only));
  CHECK(s2.x.allFinite());
  // Nothing measured.
  CHECK_FALSE(ukf.update(st, EkfMeasurement{}));
  CHECK(identical(st, before));
  // Non-finite state, and a covariance that is not positive definite.
  FilterState<NX> nan_x = st, nan_p = st, indef = st;
  nan_x.x[4] = std::nan("");
  nan_p.P(2, 5) = nan_p.P(5, 2) = std::nan("");
  indef.P(7, 7) = -1e-3;
  for (FilterState<NX>* s : {&nan_x, &nan_p, &indef}) {
    const FilterState<NX> keep = *s;
    CHECK_FALSE(ukf.update(*s, good));
    CHECK((s->x.array() == keep.x.array() || (s->x.array() != s->x.array())).all());
    CHECK(((s->P.array() == keep.P.array()) || (s->P.array() != s->P.array())).all());
  }
  typename Ukf<NX>::VecY y;
  typename Ukf<NX>::MatY Pyy;
  typename Ukf<NX>::MatXY Pxy;
  CHECK_FALSE(ukf.output_moments(indef, y, Pyy, Pxy));
  // And a good update still works.
  CHECK(ukf.update(st, good));
}

}  // namespace

TEST_CASE("UKF weights: scaled unscented transform (Wan / van der Merwe)") {
  EkfConfig cfg;  // alpha 1, beta 2, kappa 0: lambda = 0
  Ukf<9> u9(cfg, {}, kG);
  CHECK(u9.spread() == Approx(3.0).epsilon(1e-15));
  CHECK(u9.weight_mean0() == 0.0);
  CHECK(u9.weight_cov0() == Approx(2.0).epsilon(1e-15));
  CHECK(u9.weight() == Approx(1.0 / 18.0).epsilon(1e-15));
  cfg.ukf_alpha = 0.5;
  cfg.ukf_beta = 2.0;
  cfg.ukf_kappa = 1.0;
  Ukf<15> u15(cfg, {}, kG);
  // lambda = 0.25 * 16 - 15 = -11, NX + lambda = 4.
  CHECK(u15.spread() == Approx(2.0).epsilon(1e-15));
  CHECK(u15.weight_mean0() == Approx(-11.0 / 4.0).epsilon(1e-15));
  CHECK(u15.weight_cov0() == Approx(-11.0 / 4.0 + 1.0 - 0.25 + 2.0).epsilon(1e-15));
  CHECK(u15.weight() == Approx(1.0 / 8.0).epsilon(1e-15));
  CHECK(u15.weight_mean0() + 30 * u15.weight() == Approx(1.0).epsilon(1e-15));
}

TEST_CASE("UKF prediction is the EKF's exact linear one") {
  Ekf<15> ekf(bias_profile(), {}, kG);
  Ukf<15> ukf(bias_profile(), {}, kG);
  std::mt19937 rng(3);
  FilterState<15> a = random_state<15>(rng, 3.0), b = a;
  ekf.predict(a, 3);
  ukf.predict(b, 3);
  CHECK(identical(a, b));
}

TEST_CASE("sigma-point transform of the linear pose rows: C x, C P C^T, P C^T") {
  moments_of_linear_rows<9>(11);
  moments_of_linear_rows<15>(12);
}

TEST_CASE("UKF update equals the EKF update within 1e-9 where the output is linear (pose only)") {
  for (double alpha : {1.0, 0.5, 1e-3}) {
    EkfConfig paper;
    paper.ukf_alpha = alpha;
    EkfConfig bias = bias_profile();
    bias.ukf_alpha = alpha;
    pose_update_equals_ekf<9>(paper, 21);
    pose_update_equals_ekf<15>(paper, 22);
    pose_update_equals_ekf<9>(bias, 23);
    pose_update_equals_ekf<15>(bias, 24);
    EkfConfig shortform = paper;
    shortform.joseph_form = false;
    pose_update_equals_ekf<15>(shortform, 25);
  }
}

TEST_CASE("UKF update equals the EKF update with the IMU where the uncertain states enter linearly") {
  // No lever arm, and the yaw known (its variance 1e-20, uncorrelated): then g is linear in
  // every uncertain state (f_S = S_R_E E_R_0(phi) (a - g) + b_acc, omega_S = S_R_E e_z w + b_gyro),
  // and the two filters must agree on pose + IMU updates.
  for (int nx : {9, 15}) {
    const ImuMountingConfig m = mounting(Vec3(0.0, 0.0, -0.1), Vec3(2.8, -5.2, 2.3));
    std::mt19937 rng(31 + nx);
    auto run = [&](auto ekf, auto ukf, auto s) {
      auto b = s;
      s.P.row(2).setZero();
      s.P.col(2).setZero();
      s.P(2, 2) = 1e-20;
      s.x[2] = 0.3;
      b = s;
      EkfMeasurement meas;
      meas.has_pose = meas.has_imu = true;
      meas.x_E = Vec3(0.1, -0.2, 0.3);
      meas.omega_S_radps = Vec3(0.01, -0.02, 0.5);
      meas.f_S_mps2 = Vec3(1.5, -0.7, 9.9);
      REQUIRE(ekf.update(s, meas));
      REQUIRE(ukf.update(b, meas));
      INFO("NX " << nx);
      CHECK(rel((s.x - b.x).norm(), s.x.norm()) < 1e-9);
      CHECK(rel((s.P - b.P).norm(), s.P.norm()) < 1e-9);
    };
    if (nx == 9) run(Ekf<9>({}, m, kG), Ukf<9>({}, m, kG), random_state<9>(rng, 3.0));
    else run(Ekf<15>(bias_profile(), m, kG), Ukf<15>(bias_profile(), m, kG), random_state<15>(rng, 3.0));
  }
}

TEST_CASE("sigma-point mean of the centripetal term is second order: (w^2 + var w) p") {
  // Level IMU 0.1 m along E's x axis; yaw known; w = 2 rad/s with variance 0.25. The EKF
  // predicts f_x = -w^2 p_x = -0.4; the true mean (and the UKF's, for any alpha, beta, kappa)
  // is -(w^2 + var w) p_x = -0.425. The gyro is linear in w: its mean is w itself.
  for (double alpha : {1.0, 0.3}) {
    EkfConfig cfg;
    cfg.ukf_alpha = alpha;
    const ImuMountingConfig m = mounting(Vec3(0.1, 0.0, -0.05), Vec3::Zero());
    Ukf<9> ukf(cfg, m, kG);
    Ekf<9> ekf(cfg, m, kG);
    FilterState<9> s;
    s.x.setZero();
    s.x[5] = 2.0;
    s.P = (Eigen::Matrix<double, 9, 1>() << 1e-4, 1e-4, 1e-20, 0.1, 0.1, 0.25, 0.3, 0.3, 0.3)
              .finished()
              .asDiagonal();
    Ukf<9>::VecY y_u, y_e;
    Ukf<9>::MatY Pyy;
    Ukf<9>::MatXY Pxy;
    REQUIRE(ukf.output_moments(s, y_u, Pyy, Pxy));
    ekf.output(s.x, y_e);
    INFO("alpha " << alpha);
    CHECK(y_e[6] == Approx(-0.4).margin(1e-12));
    CHECK(y_u[6] == Approx(-0.425).margin(1e-12));
    CHECK(y_u[5] == Approx(2.0).margin(1e-12));
    CHECK(y_u[8] == Approx(9.81).margin(1e-12));
    // Cross covariance of f_x with w: -2 w p_x var w (both linearisations agree on it).
    CHECK(Pxy(5, 6) == Approx(-2.0 * 2.0 * 0.1 * 0.25).margin(1e-12));
  }
}

TEST_CASE("UKF converges on synthetic constant-acceleration data") {
  converge<9>();
  converge<15>();
}

TEST_CASE("UKF: non-finite measurement or state, non-positive-definite P: refused, state unchanged") {
  rejects_bad_input<9>();
  rejects_bad_input<15>();
}

TEST_CASE("filter kind names") {
  FilterKind k = FilterKind::kEkf;
  CHECK(parse_filter_kind("ukf", k));
  CHECK(k == FilterKind::kUkf);
  CHECK(std::string(filter_kind_name(k)) == "ukf");
  CHECK(parse_filter_kind("ekf", k));
  CHECK(k == FilterKind::kEkf);
  CHECK(std::string(filter_kind_name(k)) == "ekf");
  CHECK_FALSE(parse_filter_kind("UKF", k));
  CHECK_FALSE(parse_filter_kind("", k));
  CHECK(k == FilterKind::kEkf);
}
