// Robot-side motion supervisor: turns the trajectory and the safety commands into the reference
// the controller tracks (safety_cmd_t semantics):
//   RUN      follow the trajectory; after a completed reaction, resume by a smooth point-to-point
//            move to the trajectory's start pose and restart it from the beginning;
//   STOP     brake at constant deceleration (<= reaction.max_decel) to rest, then hold;
//   RETRACT  / RELEASE: brake, then move by direction .* distance (platform coordinates), hold;
//   HOLD     brake if moving, hold.
// A reaction starts on the first command of its mode and is carried out once; repeats continue
// it. The watchdog and rejected commands brake and hold like STOP. No allocation after set-up.
#pragma once

#include <cstdint>

#include "reflex/core/model.h"
#include "reflex/core/trajectory.h"
#include "scenario.h"

namespace reflex::robot {

// What the motion carries out: a safety_cmd_t mode (the message's constants, RUN 0 .. HOLD 4,
// are the one definition; motion.cpp static_asserts the values against them) or one of the
// robot side's own stops: its watchdog, or a fault (a rejected command, the backend's).
enum class MotionMode : int { kRun = 0, kStop = 1, kRetract = 2, kRelease = 3, kHold = 4, kWatchdog, kFault };
// A validated safety_cmd_t mode (validate_safety_cmd) as the motion's.
MotionMode motion_mode(std::int8_t safety_cmd_mode);

class Motion {
 public:
  enum class Phase { kRun, kResume, kBraking, kMove, kHold };
  Motion(const core::Model& model, const core::Trajectory& traj, const ReactionConfig& rc);

  // Reference at sample time t (t non-decreasing).
  void reference(double t, core::TrajectorySample& ref);
  // Applies a (validated) command or internal cause at sample time t (>= the last reference).
  // delta is the displacement for RETRACT / RELEASE.
  void command(MotionMode mode, const Vec3& delta, double t);

  Phase phase() const { return phase_; }
  MotionMode mode() const { return mode_; }
  // The reference is in motion (a trajectory segment, braking or a reaction move).
  bool moving() const;
  // Why a reaction could not be carried out as asked ("" if fine); static strings.
  const char* note() const { return note_; }

 private:
  void brake(double t);
  bool line_ok(const Vec3& a, const Vec3& b);

  const core::Model& model_;
  const core::Trajectory& traj_;
  ReactionConfig rc_;
  Phase phase_ = Phase::kRun;
  MotionMode mode_ = MotionMode::kRun;
  double t_traj0_ = 0.0;  // [s] sample time the trajectory (re)started
  double t0_ = 0.0;       // [s] start of the current braking / move
  Vec3 x0_ = Vec3::Zero(), v0_ = Vec3::Zero(), a_ = Vec3::Zero();
  double T_ = 0.0;
  bool pending_move_ = false;
  Vec3 delta_ = Vec3::Zero();
  core::P2PMove move_;
  Vec3 x_hold_ = Vec3::Zero();
  core::TrajectorySample last_;
  core::Workspace ws_;
  const char* note_ = "";
};

}  // namespace reflex::robot
