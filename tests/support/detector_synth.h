// Exact synthetic samples for detector tests: a state (x, xd, xdd) and a known external wrench
// F_ext give the motor torques through the model, eq. (1):
//   tau_m = J_x_qa^T (M_x xdd + c_x + g_x + F_fr,x - F_ext)   (Model::motor_torque).
#pragma once

#include <cmath>

#include "reflex/core/detector.h"
#include "reflex/core/model.h"

namespace synth {

using reflex::core::Vec3;

struct State {
  Vec3 x, xd, xdd;
};

// Smooth trajectory around x0: x = x0 + a .* sin(w t + p).
inline State traj(double t, const Vec3& x0 = Vec3(0.02, -0.01, 0.05),
                  const Vec3& a = Vec3(0.05, 0.04, 0.08), const Vec3& w = Vec3(6.0, 8.0, 5.0)) {
  State s;
  for (int i = 0; i < 3; ++i) {
    const double ph = w[i] * t + 0.3 * i;
    s.x[i] = x0[i] + a[i] * std::sin(ph);
    s.xd[i] = a[i] * w[i] * std::cos(ph);
    s.xdd[i] = -a[i] * w[i] * w[i] * std::sin(ph);
  }
  return s;
}

inline Vec3 motor_torque(const reflex::core::Model& m, reflex::core::Workspace& ws, const State& s,
                         const Vec3& F_ext) {
  if (!m.kinematics(s.x, s.xd, ws)) return Vec3::Constant(NAN);
  m.dynamics(ws);
  return m.motor_torque(ws, ws.M_x * s.xdd + ws.c_x + ws.g_x + ws.F_fr_x - F_ext);
}

inline reflex::core::DetectorInput input(const reflex::core::Model& m, reflex::core::Workspace& ws,
                                         std::int64_t utime_us, const State& s, const Vec3& F_ext) {
  reflex::core::DetectorInput in;
  in.utime_us = utime_us;
  in.x_E = s.x;
  in.xd_E = s.xd;
  in.xdd_ekf = s.xdd;
  in.xdd_numeric = s.xdd;
  in.tau_m_Nm = motor_torque(m, ws, s, F_ext);
  return in;
}

}  // namespace synth
