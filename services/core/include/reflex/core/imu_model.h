// IMU measurement model of the platform-mounted IMU, paper eqs. (8) and (9).
// Templated on the scalar so that the EKF (double) and the Ceres calibration (Jet) share it.
//
// Frames: 0 world (z up, gravity g_0 = [0, 0, -9.81] for the bench), E platform (rotated by phi
// about z), S sensor. R_E_S = Rx(e0) Ry(e1) Rz(e2) for intrinsic x-y-z Euler angles of S
// relative to E, so v_E = R_E_S v_S and S_R_E = R_E_S^T.
// The accelerometer measures specific force f = a - g (reads +9.81 m/s^2 along up at rest).
#pragma once

#include <cmath>

#include <Eigen/Core>

namespace reflex::core {

template <class T>
Eigen::Matrix<T, 3, 3> rotation_xyz_intrinsic(const T& ex, const T& ey, const T& ez) {
  using std::cos;
  using std::sin;
  Eigen::Matrix<T, 3, 3> Rx, Ry, Rz;
  const T z(0), o(1);
  Rx << o, z, z, z, cos(ex), -sin(ex), z, sin(ex), cos(ex);
  Ry << cos(ey), z, sin(ey), z, o, z, -sin(ey), z, cos(ey);
  Rz << cos(ez), -sin(ez), z, sin(ez), cos(ez), z, z, z, o;
  return Rx * Ry * Rz;
}

// Gyroscope and accelerometer outputs for platform state (x, xd, xdd) = ([x, y, phi], ...).
//   (E)omega_E = [0, 0, phid] (eq. 9, J_omega = I for the planar robot),
//   (S)omega = S_R_E (E)omega_E,
//   (S)a_S = S_R_E ( E_R_0 (a_0 - g_0) + (E)omegad x p + omega x (omega x p) )   (eq. 8)
// with p = (E)p_S and a_0 = [xdd, ydd, 0]. The paper writes the gravity term as + E_R_0 g
// with g pointing up; here g_0 is the gravity vector itself, hence the minus.
// This form takes the constant mounting rotation S_R_E itself (the filters compute it once);
// imu_output below takes the Euler angles (the calibration estimates them).
template <class T, class V3x, class V3p, class V3g>
void imu_output_rotated(const V3x& x, const V3x& xd, const V3x& xdd, const V3p& p_S_E_m,
                        const Eigen::Matrix<T, 3, 3>& R_S_E, const V3g& g_0_mps2,
                        Eigen::Matrix<T, 3, 1>& omega_S, Eigen::Matrix<T, 3, 1>& f_S) {
  using std::cos;
  using std::sin;
  const T c = cos(T(x[2])), s = sin(T(x[2]));
  // E_R_0 = Rz(phi)^T
  const T ax0 = T(xdd[0]) - T(g_0_mps2[0]);
  const T ay0 = T(xdd[1]) - T(g_0_mps2[1]);
  const T az0 = -T(g_0_mps2[2]);
  Eigen::Matrix<T, 3, 1> a_E(c * ax0 + s * ay0, -s * ax0 + c * ay0, az0);
  const T w = T(xd[2]), wd = T(xdd[2]);
  const T px = T(p_S_E_m[0]), py = T(p_S_E_m[1]);
  // omegad x p = wd * [-py, px, 0];  omega x (omega x p) = -w^2 [px, py, 0]
  a_E[0] += -wd * py - w * w * px;
  a_E[1] += wd * px - w * w * py;
  f_S = R_S_E * a_E;
  omega_S = R_S_E.col(2) * w;
}

// The same with the mounting as intrinsic x-y-z Euler angles of S relative to E.
template <class T, class V3x, class V3p, class V3e, class V3g>
void imu_output(const V3x& x, const V3x& xd, const V3x& xdd, const V3p& p_S_E_m,
                const V3e& euler_S_E_rad, const V3g& g_0_mps2, Eigen::Matrix<T, 3, 1>& omega_S,
                Eigen::Matrix<T, 3, 1>& f_S) {
  const Eigen::Matrix<T, 3, 3> R_S_E =
      rotation_xyz_intrinsic<T>(T(euler_S_E_rad[0]), T(euler_S_E_rad[1]), T(euler_S_E_rad[2]))
          .transpose();
  imu_output_rotated<T>(x, xd, xdd, p_S_E_m, R_S_E, g_0_mps2, omega_S, f_S);
}

}  // namespace reflex::core
