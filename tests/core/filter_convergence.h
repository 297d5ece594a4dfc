// What the filter tests share: the bias profile's filter config, an IMU mounting, and the
// constant-acceleration convergence case of the EKF and UKF tests: noise-free outputs of the
// filter's own model along x0 + v0 t + a t^2 / 2 (and constant biases with 15 states), the filter
// started at rest from a wrong pose, 2 s at 1 kHz.
#pragma once

#include <Eigen/Eigenvalues>
#include <catch2/catch.hpp>

#include "reflex/core/ekf.h"

namespace reflex::core::test {

// The bias profile's Q and r_pose (config/estimator.yaml before its IMU R came from the specs;
// the paper's values are EkfConfig's defaults): the bias states need the kinematic chain trusted.
inline EkfConfig bias_profile() {
  EkfConfig c;
  c.q_pose = Vec3::Constant(1e-12);
  c.q_vel = Vec3::Constant(1e-6);
  c.q_acc = Vec3::Constant(1.0);
  c.r_pose = Vec3(1e-8, 1e-8, 1e-6);
  return c;
}

// A measurement with a pose and an IMU sample.
inline EkfMeasurement pose_and_imu(const Vec3& x_E, const Vec3& omega_S_radps, const Vec3& f_S_mps2) {
  EkfMeasurement m;
  m.has_pose = m.has_imu = true;
  m.x_E = x_E;
  m.omega_S_radps = omega_S_radps;
  m.f_S_mps2 = f_S_mps2;
  return m;
}

inline ImuMountingConfig mounting(const Vec3& p, const Vec3& euler_deg) {
  ImuMountingConfig m;
  m.position_m = p;
  m.euler_xyz_deg = euler_deg;
  return m;
}

// acc_tol: [m/s^2] allowed error of the acceleration estimate at the end.
template <class Filter>
void check_constant_acceleration_convergence(const Filter& f, double acc_tol) {
  constexpr int NX = Filter::kStates;
  const Vec3 a(2.0, -1.0, 0.5), v0(0.1, 0.2, -0.1), x0(0.01, -0.02, 0.05);
  typename Filter::State st;
  f.init(x0 + Vec3(0.01, 0.01, 0.01), Vec3::Zero(), st);
  typename Filter::VecX xt = Filter::VecX::Zero();
  if constexpr (NX == 15) {
    xt.template segment<3>(9) = Vec3(0.2, -0.1, 0.05);
    xt.template segment<3>(12) = Vec3(0.01, 0.02, -0.03);
  }
  for (int k = 0; k <= 2000; ++k) {
    const double t = k * 1e-3;
    xt.template segment<3>(0) = x0 + v0 * t + 0.5 * a * t * t;
    xt.template segment<3>(3) = v0 + a * t;
    xt.template segment<3>(6) = a;
    typename Filter::VecY y;
    f.output(xt, y);
    EkfMeasurement meas;
    meas.has_pose = meas.has_imu = true;
    meas.x_E = y.template segment<3>(0);
    meas.omega_S_radps = y.template segment<3>(3);
    meas.f_S_mps2 = y.template segment<3>(6);
    if (k > 0) f.predict(st);
    REQUIRE(f.update(st, meas));
  }
  INFO("xdd estimate " << st.x.template segment<3>(6).transpose());
  CHECK((st.x.template segment<3>(6) - a).norm() < acc_tol);
  if constexpr (NX == 15) {
    CHECK((st.x.template segment<3>(9) - xt.template segment<3>(9)).norm() < 1e-2);
    CHECK((st.x.template segment<3>(12) - xt.template segment<3>(12)).norm() < 1e-4);
  }
  CHECK((st.x.template segment<3>(0) - xt.template segment<3>(0)).norm() < 1e-4);
  // P symmetric positive definite.
  CHECK((st.P - st.P.transpose()).norm() == 0.0);
  Eigen::SelfAdjointEigenSolver<typename Filter::MatX> es(st.P);
  CHECK(es.eigenvalues().minCoeff() > 0.0);
}

}  // namespace reflex::core::test
