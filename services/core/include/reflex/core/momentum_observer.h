// Generalized-momentum observer in operational space, paper Sec. II-C, eq. (3):
//   F^_ext = K_o ( M_x xd - p_0 - int_0^t (F_m,x - beta_x + F^_ext) dt ),
//   beta_x = g_x + F_fr,x - C_x^T xd   (using Mdot_x = C_x + C_x^T),
// whose error dynamics are the first-order lag of eq. (4): K_o^-1 dF^/dt + F^ = F_ext.
//
// Discrete time. Write s(t) = M_x xd - p_0 - int (F_m,x - beta_x) dt, the momentum residual,
// so that eq. (3) reads dF^/dt = K_o (ds/dt - F^). Between two samples s is taken linear
// (trapezoidal integral of F_m,x - beta_x), i.e. ds/dt = u_k is constant over the interval:
//   u_k = (p_k - p_{k-1}) / dt - ((F_m - beta)_k + (F_m - beta)_{k-1}) / 2,
// and the linear ODE is integrated exactly: F^_k = a F^_{k-1} + (1 - a) u_k, a = exp(-k dt).
// Unlike forward Euler (pole 1 - k dt, 28 % off in the time constant at k = 500 1/s, 1 kHz),
// this keeps the time constant 1/k exactly at any gain and any (variable) sample time.
#pragma once

#include <cmath>

#include "reflex/core/model.h"

namespace reflex::core {

class MomentumObserver {
 public:
  // gain_per_s: k of K_o = k I [1/s], > 0. max_dt_s: a larger sample gap restarts the observer.
  MomentumObserver() = default;
  explicit MomentumObserver(double gain_per_s, double max_dt_s = 0.05)
      : k_(gain_per_s), max_dt_s_(max_dt_s) {}

  double gain() const { return k_; }
  void reset() { initialised_ = false; F_hat_.setZero(); }

  // One sample: ws after kinematics() and dynamics() at (x, xd); F_m_x = J_qa_x^T tau_m.
  // t_s: sample time [s]. Returns the estimate F^_ext,x [N, N, Nm]. The first sample (or one
  // after a gap / non-increasing time) only initialises and returns zero.
  const Vec3& step(double t_s, const Workspace& ws, const Vec3& F_m_x) {
    const Vec3 p = ws.M_x * ws.xd;
    const Vec3 drive = F_m_x - (ws.g_x + ws.F_fr_x - ws.C_x.transpose() * ws.xd);  // F_m - beta
    const double dt = t_s - t_prev_s_;
    if (!initialised_ || !(dt > 0.0) || dt > max_dt_s_) {
      F_hat_.setZero();
      initialised_ = true;
    } else {
      const Vec3 u = (p - p_prev_) / dt - 0.5 * (drive + drive_prev_);
      if (dt != dt_cached_) { a_cached_ = std::exp(-k_ * dt); dt_cached_ = dt; }
      F_hat_ = a_cached_ * F_hat_ + (1.0 - a_cached_) * u;
    }
    t_prev_s_ = t_s;
    p_prev_ = p;
    drive_prev_ = drive;
    return F_hat_;
  }

  const Vec3& estimate() const { return F_hat_; }

 private:
  double k_ = 135.0;        // [1/s]
  double max_dt_s_ = 0.05;  // [s]
  bool initialised_ = false;
  double t_prev_s_ = 0.0;
  double dt_cached_ = -1.0;
  double a_cached_ = 0.0;
  Vec3 p_prev_ = Vec3::Zero();
  Vec3 drive_prev_ = Vec3::Zero();
  Vec3 F_hat_ = Vec3::Zero();
};

}  // namespace reflex::core
