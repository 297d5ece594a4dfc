// Direct method, paper eq. (5): the external wrench straight from the operational-space dynamics
//   F_ext,x = M_x xdd + c_x + g_x + F_fr,x - F_m,x,   F_m,x = J_qa_x^T tau_m  (paper III-A).
// Pose and velocity come from the kinematics (forward / differential kinematics of the encoders),
// only the acceleration xdd comes from an estimator (EKF or the numerical baseline).
#pragma once

#include "reflex/core/model.h"

namespace reflex::core {

// ws must hold kinematics() and dynamics() at the sample's (x, xd). No allocation.
inline Vec3 direct_wrench(const Model& model, const Workspace& ws, const Vec3& xdd,
                          const Vec3& tau_m_Nm) {
  return ws.M_x * xdd + ws.c_x + ws.g_x + ws.F_fr_x - model.motor_wrench(ws, tau_m_Nm);
}

}  // namespace reflex::core
