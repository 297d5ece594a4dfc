// The real bench as a robot::Backend (services/robot/backend.h): the SOEM master (master.h) under
// the robot-side sample loop. No MuJoCo, no LCM here: the loop publishes, this class talks to
// the bus. docs/hardware.md, "The EtherCAT backend", states what each fault does.
//
// One bus cycle per sample, inside apply_torques(k): sample k's torques go out, the frame comes
// back with the positions, currents and IMU sample latched as it passed (what sample k
// publishes). The controller of sample k runs before that frame, so platform_state(k) is the
// forward kinematics of the previous frame's encoders carried one period ahead with their rate
// (a real controller sees its bus one cycle late; the sim backend gives it the exact state).
//
// Fail-safe on the robot side, each latched as FAULT with the reason (the loop then brakes and
// calls quick_stop): a slave not in OP (its AL status, read in every frame: a slave in SAFE-OP
// leaves the working counter full), a frame back with the wrong working counter (a slave dropped
// off), bus.max_lost_frames frames lost in a row, the master's wall-time watchdog, a drive in
// fault or out of operation enabled, a position step beyond the speed limit (overspeed or an
// implausible encoder value: published as NaN), the IMU counter unchanged for
// imu.counter_stall_cycles, forward kinematics that cannot follow the encoders. quick_stop
// sends the drives' quick stop with the next frame and disables them once they are at rest.
// The IMU sample of frame k is stamped k - imu.delay_ms (the board's transport delay).
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "backend.h"
#include "master.h"
#include "reflex/core/model.h"
#include "reflex/ethercat/hardware_config.h"

namespace reflex::ethercat {

using core::Vec3;

class EthercatBackend final : public robot::Backend {
 public:
  // [Hz] the observer's bandwidth (critically damped alpha-beta; see xh_).
  static constexpr double kObserverBandwidth_Hz = 30.0;
  // hw: the hardware config (load_hardware); robot: the controller's robot (for the forward
  // kinematics of the encoders); interface: overrides hw.interface when not empty.
  EthercatBackend(HardwareConfig hw, const core::RobotConfig& robot, std::string interface = "");
  ~EthercatBackend() override;
  const char* name() const override { return "ethercat"; }
  // Bus to OP (identities checked, PDOs assigned, sizes checked), the drives enabled at zero
  // torque, the robot found at rest at s.x0_E. Throws std::runtime_error naming the slave /
  // position / expected / found, or what else is wrong; the drives are left disabled.
  void start(const robot::BackendStart& s) override;
  void platform_state(std::int64_t k, Vec3& x_E, Vec3& xd_E) override;
  void apply_torques(std::int64_t k, const Vec3& tau_m_Nm) override;
  void measure(std::int64_t k, robot::Measurements& m) override;
  void finish_sample(std::int64_t k) override;
  robot::BackendStatus status() const override { return {fault_, reason_}; }
  void quick_stop(const char* reason) override;

  const Master& master() const { return master_; }
  bool stopping() const { return stopping_; }

 private:
  void fault(const char* fmt, ...) __attribute__((format(printf, 2, 3)));
  void check(const JointSample& s, std::int64_t k);
  bool fk(const Vec3& q, Vec3& x);

  // The controller's state: a model-based alpha-beta observer in operational space. Encoder
  // rates at 1 kHz carry ~1e-2 rad/s of noise, which the PD's kd (226 1/s) turns into ~1 Nm of
  // torque chatter (the sim's controller sees the exact state); the observer integrates the
  // acceleration that the applied torque produces by the model (eq. 1: M_x xdd = J_qa_x^T tau_m -
  // c_x - g_x - F_fr,x) and corrects with the forward kinematics of each frame's encoders.
  Vec3 xh_ = Vec3::Zero(), vh_ = Vec3::Zero();   // estimate at the last frame's sample
  Vec3 xp_ = Vec3::Zero(), vp_ = Vec3::Zero();   // prediction for the current sample
  Vec3 acc_ = Vec3::Zero();                      // model acceleration of the last torque
  double alpha_ = 0.0, beta_ = 0.0;
  HardwareConfig hw_;
  std::string interface_;
  Master master_;
  core::Model model_;
  core::Workspace ws_;
  double T_ = 1e-3;
  std::int64_t imu_delay_ = 0;  // [samples] imu.delay_ms
  bool started_ = false;
  // Sample k's measurement (the frame of apply_torques(k)), and the newest one for the next
  // sample's controller.
  Vec3 q_ = Vec3::Zero(), qd_ = Vec3::Zero(), tau_meas_ = Vec3::Zero();
  Vec3 x_seed_ = Vec3::Zero();  // last forward-kinematics solution (the next one's seed)
  bool have_q_ = false;
  JointSample last_{};
  int lost_in_row_ = 0;
  bool fault_ = false;
  char reason_[320] = "";
  bool stopping_ = false, disabled_ = false;
  int stop_cycles_ = 0;
};

}  // namespace reflex::ethercat
