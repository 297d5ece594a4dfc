#include "motion.h"

#include <algorithm>
#include <cmath>

#include "reflex/safety_cmd_t.hpp"

namespace reflex::robot {

Motion::Motion(const core::Model& model, const core::Trajectory& traj, const ReactionConfig& rc)
    : model_(model), traj_(traj), rc_(rc) {
  traj_.eval(0.0, last_);
  x_hold_ = last_.x;
}

bool Motion::moving() const {
  switch (phase_) {
    case Phase::kHold:
      return false;
    case Phase::kRun:
      return last_.xd.squaredNorm() > 0.0 || last_.xdd.squaredNorm() > 0.0;
    default:
      return true;
  }
}

bool Motion::line_ok(const Vec3& a, const Vec3& b) {
  for (int i = 0; i <= 20; ++i) {
    const Vec3 x = a + (b - a) * (i / 20.0);
    if (!model_.kinematics(x, Vec3::Zero(), ws_) || !model_.within_limits(ws_)) return false;
  }
  return true;
}

void Motion::brake(double t) {
  x0_ = last_.x;
  v0_ = last_.xd;
  t0_ = t;
  const double Tt = v0_.head<2>().norm() / rc_.max_decel_mps2;
  const double Tr = std::abs(v0_[2]) / rc_.max_angdecel_radps2;
  T_ = std::max(Tt, Tr);
  a_ = T_ > 0.0 ? Vec3(-v0_ / T_) : Vec3::Zero();
  phase_ = Phase::kBraking;
}

static_assert(static_cast<int>(MotionMode::kRun) == reflex::safety_cmd_t::RUN &&
                  static_cast<int>(MotionMode::kStop) == reflex::safety_cmd_t::STOP &&
                  static_cast<int>(MotionMode::kRetract) == reflex::safety_cmd_t::RETRACT &&
                  static_cast<int>(MotionMode::kRelease) == reflex::safety_cmd_t::RELEASE &&
                  static_cast<int>(MotionMode::kHold) == reflex::safety_cmd_t::HOLD,
              "MotionMode's first values are safety_cmd_t's modes");

MotionMode motion_mode(std::int8_t safety_cmd_mode) { return static_cast<MotionMode>(safety_cmd_mode); }

void Motion::command(MotionMode mode, const Vec3& delta, double t) {
  // Reactions start from the reference state at t, the sample they take effect at, so the
  // reference stays continuous (starting from the previous sample's state would step back).
  core::TrajectorySample now;
  reference(t, now);
  if (mode == MotionMode::kRun) {
    if (phase_ == Phase::kHold) {
      // Resume: back to the trajectory's start at rest, then restart it.
      move_ = core::P2PMove(last_.x, traj_.start(), rc_.move);
      t0_ = t;
      phase_ = Phase::kResume;
      mode_ = mode;
      note_ = "";
    }
    return;  // already running, or a reaction is still being carried out
  }
  if (mode == mode_) return;  // a repeat continues the reaction
  mode_ = mode;
  note_ = "";
  pending_move_ = (mode == MotionMode::kRetract || mode == MotionMode::kRelease);
  delta_ = delta;
  brake(t);
}

void Motion::reference(double t, core::TrajectorySample& ref) {
  for (;;) {
    switch (phase_) {
      case Phase::kRun:
        traj_.eval(t - t_traj0_, ref);
        break;
      case Phase::kResume:
        if (t - t0_ >= move_.duration()) {
          phase_ = Phase::kRun;
          t_traj0_ = t;
          continue;
        }
        move_.eval(t - t0_, ref);
        break;
      case Phase::kBraking: {
        const double tau = t - t0_;
        if (tau >= T_) {
          const Vec3 x_end = x0_ + 0.5 * v0_ * T_;
          if (pending_move_) {
            pending_move_ = false;
            const Vec3 target = x_end + delta_;
            if (line_ok(x_end, target)) {
              move_ = core::P2PMove(x_end, target, rc_.move);
              t0_ = t0_ + T_;
              phase_ = Phase::kMove;
              continue;
            }
            note_ = "reaction move would leave the task space: holding instead";
          }
          x_hold_ = x_end;
          phase_ = Phase::kHold;
          continue;
        }
        ref.x = x0_ + v0_ * tau + 0.5 * a_ * tau * tau;
        ref.xd = v0_ + a_ * tau;
        ref.xdd = a_;
        break;
      }
      case Phase::kMove:
        if (t - t0_ >= move_.duration()) {
          x_hold_ = move_.end();
          phase_ = Phase::kHold;
          continue;
        }
        move_.eval(t - t0_, ref);
        break;
      case Phase::kHold:
        ref.x = x_hold_;
        ref.xd.setZero();
        ref.xdd.setZero();
        break;
    }
    break;
  }
  last_ = ref;
}

}  // namespace reflex::robot
