#include "reflex/core/controller.h"

#include <algorithm>

namespace reflex::core {

ControlStatus Controller::compute(const Vec3& x, const Vec3& xd, const TrajectorySample& ref,
                                  Workspace& ws, Vec3& tau) const {
  if (!model_.kinematics(x, xd, ws)) {
    tau.setZero();
    return ControlStatus::kKinematicsFailed;
  }
  model_.dynamics(ws);
  const Vec3 xdd_cmd = ref.xdd + cfg_.kd.cwiseProduct(ref.xd - xd) + cfg_.kp.cwiseProduct(ref.x - x);
  Vec3 F = ws.M_x * xdd_cmd + ws.c_x + ws.g_x;
  if (cfg_.friction_compensation) F += ws.F_fr_x;
  tau = model_.motor_torque(ws, F);
  ControlStatus st = ControlStatus::kOk;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(tau[i]) > cfg_.max_torque_Nm) {
      tau[i] = std::clamp(tau[i], -cfg_.max_torque_Nm, cfg_.max_torque_Nm);
      st = ControlStatus::kSaturated;
    }
  }
  return st;
}

}  // namespace reflex::core
