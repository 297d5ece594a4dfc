// Operational-space computed-torque controller with PD feedback on top of the core model
// (eq. 1 solved for the motor wrench with F_ext = 0):
//   F_m,x = M_x (xdd_d + K_d (xd_d - xd) + K_p (x_d - x)) + c_x + g_x + F_fr_x,
//   tau_m = J_x_qa^T F_m,x (Model::motor_torque), then limited per joint.
// With an exact model the tracking error obeys e'' + K_d e' + K_p e = 0.
#pragma once

#include "reflex/core/model.h"
#include "reflex/core/trajectory.h"

namespace reflex::core {

struct ControllerConfig {
  Vec3 kp{15791.4, 15791.4, 15791.4};  // [1/s^2] per axis (x, y, phi); (2 pi 20 Hz)^2, > 0
  Vec3 kd{226.2, 226.2, 226.2};        // [1/s] 2 * 0.9 * omega, > 0
  double max_torque_Nm = 40.0;         // [Nm] |tau_m,i| limit per active joint, (0, 1000] (the fast
                                       // rectangle needs 18 Nm; bounds the push after a contact)
  bool friction_compensation = true;   // feed forward F_fr_x at the measured velocity
};

enum class ControlStatus : int { kOk = 0, kSaturated = 1, kKinematicsFailed = 2 };

class Controller {
 public:
  Controller(const Model& model, const ControllerConfig& cfg) : model_(model), cfg_(cfg) {}
  // State (x, xd) of the platform, reference ref. Writes tau_m [Nm]; ws is scratch (filled with
  // kinematics and dynamics at the state). On kKinematicsFailed tau is zero.
  ControlStatus compute(const Vec3& x, const Vec3& xd, const TrajectorySample& ref,
                        Workspace& ws, Vec3& tau_m_Nm) const;
  const ControllerConfig& config() const { return cfg_; }

 private:
  const Model& model_;
  ControllerConfig cfg_;
};

}  // namespace reflex::core
