// EKF unit tests: output model known answers (gravity, lever arm), analytic Jacobian vs finite
// differences, convergence on constant-acceleration data, covariance properties, observability,
// and the numerical baseline's filter.
#include <cmath>
#include <complex>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <catch2/catch.hpp>

#include "filter_convergence.h"
#include "reflex/core/ekf.h"
#include "reflex/core/numeric_diff.h"

using namespace reflex::core;

namespace {
const Vec3 kG(0.0, 0.0, -9.81);
constexpr double kPi = 3.14159265358979323846;

using test::mounting;

// Independent rotation of S relative to E: intrinsic x-y-z = Rx * Ry * Rz (Eigen AngleAxis).
Mat3 R_E_S_of(const Vec3& euler_deg) {
  const Vec3 e = euler_deg * kPi / 180.0;
  return (Eigen::AngleAxisd(e[0], Vec3::UnitX()) * Eigen::AngleAxisd(e[1], Vec3::UnitY()) *
          Eigen::AngleAxisd(e[2], Vec3::UnitZ()))
      .toRotationMatrix();
}

template <int NX>
typename Ekf<NX>::VecX state(const Vec3& x, const Vec3& xd, const Vec3& xdd) {
  typename Ekf<NX>::VecX s = Ekf<NX>::VecX::Zero();
  s.template segment<3>(0) = x;
  s.template segment<3>(3) = xd;
  s.template segment<3>(6) = xdd;
  return s;
}
}  // namespace

TEST_CASE("output model: level IMU at rest reads +g up and no rotation") {
  Ekf<9> ekf({}, mounting(Vec3(0.03, -0.02, -0.1), Vec3::Zero()), kG);
  Ekf<9>::VecY y;
  ekf.output(state<9>(Vec3(0.1, -0.05, 0.3), Vec3::Zero(), Vec3::Zero()), y);
  CHECK(y.segment<3>(0).isApprox(Vec3(0.1, -0.05, 0.3)));
  CHECK(y.segment<3>(3).norm() < 1e-15);
  CHECK((y.segment<3>(6) - Vec3(0, 0, 9.81)).norm() < 1e-12);
}

TEST_CASE("output model: tilted mounting at rest gives f_S = R_E_S^T [0, 0, 9.81]") {
  const Vec3 eul(10.0, -20.0, 30.0);
  Ekf<9> ekf({}, mounting(Vec3(0.075, 0.054, -0.097), eul), kG);
  Ekf<9>::VecY y;
  for (double phi : {0.0, 0.4, -0.3}) {  // platform yaw is about gravity: no effect at rest
    ekf.output(state<9>(Vec3(0, 0, phi), Vec3::Zero(), Vec3::Zero()), y);
    const Vec3 expect = R_E_S_of(eul).transpose() * Vec3(0, 0, 9.81);
    CHECK((y.segment<3>(6) - expect).norm() < 1e-12);
    CHECK(std::abs(y.segment<3>(6).norm() - 9.81) < 1e-12);
  }
}

TEST_CASE("output model: pure rotation gives centripetal and tangential lever-arm terms") {
  // IMU 0.1 m along E's x axis, level: omega x (omega x p) = -w^2 p, omegad x p = wd * p_perp.
  Ekf<9> ekf({}, mounting(Vec3(0.1, 0.0, -0.05), Vec3::Zero()), kG);
  Ekf<9>::VecY y;
  const double w = 2.0, wd = 3.0;
  ekf.output(state<9>(Vec3(0, 0, 0.25), Vec3(0, 0, w), Vec3::Zero()), y);
  CHECK((y.segment<3>(6) - Vec3(-w * w * 0.1, 0.0, 9.81)).norm() < 1e-12);
  CHECK((y.segment<3>(3) - Vec3(0, 0, w)).norm() < 1e-15);
  ekf.output(state<9>(Vec3(0, 0, 0.25), Vec3::Zero(), Vec3(0, 0, wd)), y);
  CHECK((y.segment<3>(6) - Vec3(0.0, wd * 0.1, 9.81)).norm() < 1e-12);
  // Independent check with a tilted sensor: rotate the E-frame answer into S.
  const Vec3 eul(2.8, -5.2, 2.3);
  Ekf<9> tilted({}, mounting(Vec3(0.0, 0.1, 0.0), eul), kG);
  tilted.output(state<9>(Vec3(0, 0, -0.2), Vec3(0, 0, w), Vec3(0, 0, wd)), y);
  const Vec3 a_E(-wd * 0.1, -w * w * 0.1, 9.81);
  CHECK((y.segment<3>(6) - R_E_S_of(eul).transpose() * a_E).norm() < 1e-12);
  CHECK((y.segment<3>(3) - R_E_S_of(eul).transpose() * Vec3(0, 0, w)).norm() < 1e-14);
}

TEST_CASE("output model: platform translation acceleration is seen in the rotated frame") {
  Ekf<9> ekf({}, mounting(Vec3::Zero(), Vec3::Zero()), kG);
  Ekf<9>::VecY y;
  const double phi = kPi / 2;  // E's x axis along world y
  ekf.output(state<9>(Vec3(0, 0, phi), Vec3::Zero(), Vec3(0, 2.0, 0)), y);
  CHECK((y.segment<3>(6) - Vec3(2.0, 0.0, 9.81)).norm() < 1e-12);
}

template <int NX>
void check_jacobian(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Vec3 eul(20 * u(rng), 20 * u(rng), 40 * u(rng));
  const Vec3 p(0.1 * u(rng), 0.1 * u(rng), -0.1);
  Ekf<NX> ekf({}, mounting(p, eul), kG);
  for (int trial = 0; trial < 20; ++trial) {
    typename Ekf<NX>::VecX x;
    for (int i = 0; i < NX; ++i) x[i] = 3.0 * u(rng);
    typename Ekf<NX>::MatYX C, Cfd;
    ekf.output_jacobian(x, C);
    for (int j = 0; j < NX; ++j) {
      const double h = 1e-6;
      typename Ekf<NX>::VecX xp = x, xm = x;
      xp[j] += h;
      xm[j] -= h;
      typename Ekf<NX>::VecY yp, ym;
      ekf.output(xp, yp);
      ekf.output(xm, ym);
      Cfd.col(j) = (yp - ym) / (2 * h);
    }
    INFO("trial " << trial << "\nC=\n" << C << "\nCfd=\n" << Cfd);
    CHECK((C - Cfd).cwiseAbs().maxCoeff() < 1e-7 * (1.0 + C.cwiseAbs().maxCoeff()));
  }
}

TEST_CASE("analytic output Jacobian C_k matches central finite differences") {
  check_jacobian<9>(1);
  check_jacobian<9>(2);
  check_jacobian<15>(3);
}

TEST_CASE("transition matrix is eq. (6)") {
  EkfConfig cfg;
  cfg.sample_time_s = 0.002;
  Ekf<9> ekf(cfg, {}, kG);
  const auto& A = ekf.transition();
  CHECK(A(0, 3) == 0.002);
  CHECK(A(0, 6) == Approx(0.5 * 0.002 * 0.002));
  CHECK(A(3, 6) == 0.002);
  CHECK(A(6, 6) == 1.0);
  CHECK(A(6, 0) == 0.0);
  CHECK(ekf.process_noise()(6, 6) == 1e5);
  CHECK(ekf.measurement_noise()[0] == Approx(0.12));
}

template <int NX>
void check_predict() {
  Ekf<NX> ekf({}, {}, kG);
  typename Ekf<NX>::State st;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  typename Ekf<NX>::MatX L;
  for (int i = 0; i < NX * NX; ++i) L.data()[i] = u(rng);
  st.P = L * L.transpose();
  for (int i = 0; i < NX; ++i) st.x[i] = u(rng);
  const auto& A = ekf.transition();
  const typename Ekf<NX>::VecX x_ref = A * A * st.x;
  const typename Ekf<NX>::MatX P1 = A * st.P * A.transpose() + ekf.process_noise();
  const typename Ekf<NX>::MatX P_ref = A * P1 * A.transpose() + ekf.process_noise();
  ekf.predict(st, 2);
  CHECK((st.x - x_ref).norm() < 1e-14);
  CHECK((st.P - P_ref).norm() < 1e-9 * P_ref.norm());
}

TEST_CASE("structured prediction equals A P A^T + Q (line 3)") {
  check_predict<9>();
  check_predict<15>();
}

template <int NX>
void converge(bool joseph) {
  // True motion with constant acceleration and a fixed lever arm; noise-free outputs of the same
  // model; the filter starts at rest from a wrong pose and must lock on.
  // The paper's Q lets the velocity random-walk by ~3 m/s per sample, which hides a constant
  // accelerometer bias; the bias states need the kinematic chain trusted (config/estimator.yaml).
  EkfConfig cfg = NX == 15 ? test::bias_profile() : EkfConfig{};
  cfg.joseph_form = joseph;
  const ImuMountingConfig m = mounting(Vec3(0.05, -0.03, -0.1), Vec3(2.8, -5.2, 2.3));
  const Ekf<NX> ekf(cfg, m, kG);
  test::check_constant_acceleration_convergence(ekf, NX == 9 ? 1e-6 : 1e-2);
}

TEST_CASE("converges on synthetic constant-acceleration data") {
  converge<9>(true);
  converge<9>(false);
  converge<15>(true);
}

TEST_CASE("Joseph and short covariance updates agree for the optimal gain") {
  Ekf<9> ekf_j({}, mounting(Vec3(0.05, 0.02, -0.1), Vec3(1, 2, 3)), kG);
  EkfConfig c;
  c.joseph_form = false;
  Ekf<9> ekf_s(c, mounting(Vec3(0.05, 0.02, -0.1), Vec3(1, 2, 3)), kG);
  Ekf<9>::State a, b;
  ekf_j.init(Vec3(0.1, 0.0, 0.1), Vec3(0.2, 0.1, 0.3), a);
  ekf_s.init(Vec3(0.1, 0.0, 0.1), Vec3(0.2, 0.1, 0.3), b);
  const EkfMeasurement m = test::pose_and_imu(Vec3(0.11, 0.0, 0.1), Vec3(0, 0, 0.3), Vec3(0.5, 0.2, 9.8));
  for (int k = 0; k < 5; ++k) {
    ekf_j.predict(a);
    ekf_s.predict(b);
    ekf_j.update(a, m);
    ekf_s.update(b, m);
  }
  CHECK((a.x - b.x).norm() < 1e-9 * (1 + a.x.norm()));
  CHECK((a.P - b.P).norm() < 1e-8 * a.P.norm());
}

TEST_CASE("partial measurements: pose only and IMU only") {
  Ekf<9> ekf({}, {}, kG);
  Ekf<9>::State st;
  ekf.init(Vec3::Zero(), Vec3::Zero(), st);
  EkfMeasurement none;
  CHECK_FALSE(ekf.update(st, none));
  EkfMeasurement pose;
  pose.has_pose = true;
  pose.x_E = Vec3(0.01, 0, 0);
  ekf.predict(st);
  CHECK(ekf.update(st, pose));
  CHECK(st.x[0] > 0.0);
  EkfMeasurement imu;
  imu.has_imu = true;
  imu.f_S_mps2 = Vec3(1.0, 0.0, 9.81);
  ekf.predict(st);
  CHECK(ekf.update(st, imu));
  CHECK(st.x[6] > 0.5);  // the accelerometer dominates xdd (R_acc << Q_acc)
}

TEST_CASE("local observability: full rank with the paper's outputs, lost without the pose") {
  Ekf<9> ekf({}, mounting(Vec3(-0.005, 0.001, -0.097), Vec3(2.8, -5.2, 2.3)), kG);
  bool obs = false;
  const double sv = ekf.observability(state<9>(Vec3(0.1, 0.0, 0.1), Vec3(1, 0, 0.5), Vec3(5, 3, 1)), obs);
  CHECK(obs);
  CHECK(sv > 1e-8);  // ~4e-7: pose, gyro and accelerometer over 9 samples
  Ekf<15> ekf15({}, mounting(Vec3(-0.005, 0.001, -0.097), Vec3(2.8, -5.2, 2.3)), kG);
  Ekf<15>::VecX x15 = Ekf<15>::VecX::Zero();
  const double sv15 = ekf15.observability(x15, obs);
  CHECK(obs);
  CHECK(sv15 > 1e-8);
  CHECK(sv15 < sv);  // biases make it weaker
  // Without a usable pose (huge R), x and y themselves are not observable from an IMU.
  EkfConfig nopose;
  nopose.r_pose = Vec3::Constant(1e40);
  Ekf<9> blind(nopose, mounting(Vec3(-0.005, 0.001, -0.097), Vec3(2.8, -5.2, 2.3)), kG);
  const double sv_blind = blind.observability(state<9>(Vec3(0.1, 0.0, 0.1), Vec3(1, 0, 0.5), Vec3(5, 3, 1)), obs);
  CHECK_FALSE(obs);
  CHECK(sv_blind < 1e-20);
}

TEST_CASE("numerical baseline: Butterworth DC gain 1 and -3 dB at the cut-off") {
  Butterworth2 lp(20.0, 1e-3);
  const double sb = lp.b[0] + lp.b[1] + lp.b[2], sa = 1 + lp.a[0] + lp.a[1];
  CHECK(sb / sa == Approx(1.0).epsilon(1e-12));
  const std::complex<double> z = std::polar(1.0, -2 * kPi * 20.0 * 1e-3);
  const std::complex<double> H = (lp.b[0] + lp.b[1] * z + lp.b[2] * z * z) /
                                 (1.0 + lp.a[0] * z + lp.a[1] * z * z);
  CHECK(std::abs(H) == Approx(1.0 / std::sqrt(2.0)).epsilon(1e-9));
}

TEST_CASE("numerical baseline: double difference of a parabola gives its acceleration, also over gaps") {
  NumericAccel na;
  const Vec3 a(3.0, -2.0, 1.0);
  Vec3 out;
  std::int64_t t = 0;
  for (int k = 0; k < 500; ++k) {
    t += (k % 50 == 7) ? 3000 : 1000;  // an occasional gap of two samples
    const double ts = t * 1e-6;
    out = na.step(0.5 * a * ts * ts + Vec3(0.1, 0.2, 0.3), t);
  }
  CHECK(na.ready());
  CHECK((out - a).norm() < 1e-6);
}
