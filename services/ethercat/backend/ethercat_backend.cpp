#include "ethercat_backend.h"

#include <time.h>

#include <Eigen/Dense>

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <stdexcept>

namespace reflex::ethercat {

namespace {

// [s] how long start() waits for the slaves to answer at all (an emulator or a bus powering up).
constexpr double kAnswerWait_s = 5.0;
// [cycles] to operation enabled (the sequencer needs 3-6; fault resets add 10 each).
constexpr int kEnableCycles = 500;
// [cycles] after a quick stop, the drives are disabled once all of them report it done, at the
// latest after this many (a drive's own quick-stop ramp; the emulator's takes 20).
constexpr int kQuickStopCycles = 200;
// Start pose tolerance: the robot must stand where the trajectory starts.
constexpr double kStartTol_m = 2e-3, kStartTol_rad = 1.0 * M_PI / 180.0;

void sleep_until(timespec& t, long period_ns) {
  t.tv_nsec += period_ns;
  while (t.tv_nsec >= 1000000000L) {
    t.tv_nsec -= 1000000000L;
    ++t.tv_sec;
  }
  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr);
}

double now_s() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

}  // namespace

EthercatBackend::EthercatBackend(HardwareConfig hw, const core::RobotConfig& robot, std::string interface)
    : hw_(hw), interface_(std::move(interface)), master_(std::move(hw)), model_(robot) {}

EthercatBackend::~EthercatBackend() {
  if (!started_) return;
  // Leave the drives without torque before the bus goes back to INIT.
  master_.request(DriveRequest::Disable);
  const std::array<double, kNumDrives> zero{};
  for (int i = 0; i < 3; ++i) master_.cycle(zero);
  master_.stop();
}

void EthercatBackend::fault(const char* fmt, ...) {
  if (fault_) return;  // the first reason is the one that counts
  fault_ = true;
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(reason_, sizeof reason_, fmt, ap);
  va_end(ap);
}

bool EthercatBackend::fk(const Vec3& q, Vec3& x) {
  Vec3 xs = x_seed_;
  const core::FkStatus st = model_.forward_kinematics(q, xs);
  if (st != core::FkStatus::kConverged || !xs.allFinite()) return false;
  x = x_seed_ = xs;
  return true;
}

void EthercatBackend::start(const robot::BackendStart& s) {
  T_ = s.sample_period_s;
  if (std::abs(T_ - hw_.cycle_time_s) > 1e-9)
    throw std::runtime_error("EtherCAT backend: the scenario's sample_period_s (" + std::to_string(T_) +
                             " s) differs from bus.cycle_time_ms in " + hw_.file + " (" +
                             std::to_string(hw_.cycle_time_s) + " s): the bus cycle is the sample clock");
  imu_delay_ = std::llround(hw_.imu.delay_ms * 1e-3 / T_);
  if (std::abs(imu_delay_ * T_ - hw_.imu.delay_ms * 1e-3) > 1e-9)
    throw std::runtime_error("EtherCAT backend: imu.delay_ms = " + std::to_string(hw_.imu.delay_ms) + " in " + hw_.file +
                             " is not a whole number of " + std::to_string(T_ * 1e3) + " ms cycles");
  // The slaves may not answer yet (emulator starting, bus powering up): retry only that.
  const double t_end = now_s() + kAnswerWait_s;
  for (;;) {
    try {
      master_.start(interface_);
      break;
    } catch (const MasterError& e) {
      const bool silent = std::string(e.what()).find("no slaves answer") != std::string::npos;
      if (!silent || now_s() > t_end) throw std::runtime_error(e.what());
      timespec ts{0, 100000000L};
      nanosleep(&ts, nullptr);
    }
  }
  started_ = true;
  // Enable at zero torque, one cycle per period.
  master_.request(DriveRequest::Enable);
  const std::array<double, kNumDrives> zero{};
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  const long period_ns = static_cast<long>(std::llround(T_ * 1e9));
  JointSample js{};
  int good = 0;
  for (int c = 0; c < kEnableCycles; ++c) {
    js = master_.cycle(zero);
    good += js.ok;
    if (js.ok && js.torque_enabled) break;
    sleep_until(t, period_ns);
  }
  if (!(js.ok && js.torque_enabled)) {
    std::string msg = "EtherCAT backend: the drives did not reach operation enabled within " +
                      std::to_string(kEnableCycles) + " cycles (" + std::to_string(good) + " good exchanges):";
    for (const auto& d : hw_.drives)
      msg += "\n  position " + std::to_string(d.position) + " (" + d.name + "): " + to_string(js.state[d.joint]);
    master_.request(DriveRequest::Disable);
    throw std::runtime_error(msg);
  }
  for (int j = 0; j < 3; ++j) q_[j] = js.q_rad[j];
  qd_.setZero();
  have_q_ = true;
  last_ = js;
  // The trajectory starts at rest at x0: the robot must stand there.
  x_seed_ = s.x0_E;
  Vec3 x;
  if (!fk(q_, x)) {
    master_.request(DriveRequest::Disable);
    char buf[240];
    std::snprintf(buf, sizeof buf, "EtherCAT backend: no forward kinematics for the encoders' q = (%.4f, %.4f, %.4f) rad "
                  "near the start pose (%.4f m, %.4f m, %.2f deg)", q_[0], q_[1], q_[2], s.x0_E[0], s.x0_E[1],
                  s.x0_E[2] * 180.0 / M_PI);
    throw std::runtime_error(buf);
  }
  const Vec3 e = x - s.x0_E;
  if (std::hypot(e[0], e[1]) > kStartTol_m || std::abs(e[2]) > kStartTol_rad) {
    master_.request(DriveRequest::Disable);
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "EtherCAT backend: the robot stands at (%.4f m, %.4f m, %.2f deg) by its encoders, the trajectory "
                  "starts at (%.4f m, %.4f m, %.2f deg): more than %.0f mm / %.0f deg apart; move it there first",
                  x[0], x[1], x[2] * 180.0 / M_PI, s.x0_E[0], s.x0_E[1], s.x0_E[2] * 180.0 / M_PI, kStartTol_m * 1e3,
                  kStartTol_rad * 180.0 / M_PI);
    throw std::runtime_error(buf);
  }
  // The observer starts at rest where the encoders say (critically damped: alpha = 1 - th^2,
  // beta = (1 - th)^2 with th = exp(-2 pi f T)).
  const double th = std::exp(-2.0 * M_PI * kObserverBandwidth_Hz * T_);
  alpha_ = 1.0 - th * th;
  beta_ = (1.0 - th) * (1.0 - th);
  xh_ = x;
  vh_.setZero();
  acc_.setZero();
}

void EthercatBackend::platform_state(std::int64_t k, Vec3& x, Vec3& xd) {
  // The last frame's estimate carried one period ahead with the last torque's acceleration.
  xp_ = xh_ + T_ * vh_ + 0.5 * T_ * T_ * acc_;
  vp_ = vh_ + T_ * acc_;
  x = xp_;
  xd = vp_;
  if (!xp_.allFinite() || !vp_.allFinite()) {
    fault("state observer diverged at sample %lld", static_cast<long long>(k));
    x = x_seed_;
    xd.setZero();
  }
}

void EthercatBackend::check(const JointSample& s, std::int64_t k) {
  const long long kk = static_cast<long long>(k);
  // A slave out of OP first: it names the slave, and a slave in SAFE-OP leaves the working
  // counter full (a slave in PRE-OP or one that dropped off also shortens it, below).
  if (s.al_position > 0) {
    const char* name = s.al_position == hw_.imu.position ? hw_.imu.name.c_str() : "slave";
    for (const auto& d : hw_.drives)
      if (d.position == s.al_position) name = d.name.c_str();
    if (s.al.answered)
      fault("%s (position %d) left OP: AL state %s%s, AL status code 0x%04x (%s) at sample %lld", name,
            s.al_position, al_state_text(s.al.status), (s.al.status & 0x10) ? " with the error flag" : "", s.al.code,
            al_code_text(s.al.code), kk);
    else
      fault("%s (position %d) does not answer (AL status read without working counter) at sample %lld", name,
            s.al_position, kk);
  }
  if (s.wkc < 0) {
    ++lost_in_row_;
    if (lost_in_row_ >= hw_.max_lost_frames)
      fault("%d process-data frames lost in a row at sample %lld (bus.max_lost_frames %d)", lost_in_row_, kk,
            hw_.max_lost_frames);
  } else {
    lost_in_row_ = 0;
    if (!s.ok)
      fault("working counter %d, expected %d at sample %lld: a slave left OP or dropped off the bus", s.wkc,
            master_.expected_wkc(), kk);
  }
  if (s.watchdog_expired)
    fault("EtherCAT watchdog: no valid exchange for %.0f ms (bus.watchdog_ms) at sample %lld", hw_.watchdog_s * 1e3, kk);
  for (const auto& d : hw_.drives)
    if (s.overspeed[d.joint])
      fault("%s (position %d): position step of %.3f rad in one cycle, above limits.speed_radps %.1f rad/s "
            "(overspeed or an implausible encoder value) at sample %lld", d.name.c_str(), d.position,
            s.step_rad[d.joint], d.speed_limit_radps, kk);
  if (s.ok && !stopping_) {
    for (const auto& d : hw_.drives) {
      const DriveState st = s.state[d.joint];
      if (st == DriveState::Fault || st == DriveState::FaultReactionActive)
        fault("%s (position %d, joint %d): drive %s at sample %lld", d.name.c_str(), d.position, d.joint,
              to_string(st), kk);
      else if (st != DriveState::OperationEnabled)
        fault("%s (position %d, joint %d): left operation enabled (now %s) at sample %lld", d.name.c_str(),
              d.position, d.joint, to_string(st), kk);
    }
  }
  if (s.imu_stalled)
    fault("%s (position %d): IMU sample counter unchanged for %d cycles (imu.counter_stall_cycles) at sample %lld",
          hw_.imu.name.c_str(), hw_.imu.position, hw_.imu.counter_stall_cycles, kk);
}

void EthercatBackend::apply_torques(std::int64_t k, const Vec3& tau) {
  // The enable cycles before sample 0 may lie longer ago than the watchdog (start-up of the
  // loop): the first sample re-arms it (the drives are enabled already, nothing else changes).
  if (k == 0 && !stopping_) master_.request(DriveRequest::Enable);
  const std::array<double, kNumDrives> t{tau[0], tau[1], tau[2]};
  // The acceleration this torque produces by the model, at the predicted state (the drives act
  // only in operation enabled).
  acc_.setZero();
  if (last_.torque_enabled && !stopping_ && model_.kinematics(xp_, vp_, ws_)) {
    model_.dynamics(ws_);
    const Vec3 F = ws_.J_qa_x.transpose() * tau - ws_.c_x - ws_.g_x - ws_.F_fr_x;
    acc_ = ws_.M_x.ldlt().solve(F);
    if (!acc_.allFinite()) acc_.setZero();
  }
  const JointSample s = master_.cycle(t);
  check(s, k);
  last_ = s;
  if (s.ok) {
    Vec3 q;
    for (int j = 0; j < 3; ++j) {
      q[j] = s.q_rad[j];
      tau_meas_[j] = s.tau_measured_Nm[j];
    }
    qd_ = (k == 0 || !have_q_) ? Vec3::Zero() : Vec3((q - q_) / T_);
    q_ = q;
    have_q_ = true;
    // A position step no joint can make in one cycle is no measurement (an encoder glitch, or an
    // overspeed that has latched the fault above): it goes out as NaN (the estimator rejects it as
    // a sensor fault, as the sim's NaN encoder drill), never as a pose, and does not correct the
    // observer.
    bool plausible = true;
    for (const auto& d : hw_.drives)
      if (s.step_exceeded[d.joint]) {
        plausible = false;
        q_[d.joint] = qd_[d.joint] = std::nan("");
      }
    // Observer correction with this frame's pose (sample k).
    Vec3 z;
    x_seed_ = xp_;
    if (!plausible) {
      xh_ = xp_;
      vh_ = vp_;
      have_q_ = false;  // the next rate is not a difference to the glitch
    } else if (fk(q_, z)) {
      const Vec3 r = z - xp_;
      xh_ = xp_ + alpha_ * r;
      vh_ = vp_ + (beta_ / T_) * r;
    } else {
      fault("forward kinematics failed at sample %lld for q = (%.4f, %.4f, %.4f) rad", static_cast<long long>(k),
            q_[0], q_[1], q_[2]);
      xh_ = xp_;
      vh_ = vp_;
    }
  } else {
    // No valid frame: the joints of this sample are the previous ones carried on with their rate
    // (at most bus.max_lost_frames - 1 samples in a row before the fault above), the observer
    // runs on its prediction.
    q_ += qd_ * T_;
    xh_ = xp_;
    vh_ = vp_;
  }
}

void EthercatBackend::measure(std::int64_t k, robot::Measurements& m) {
  m.q_a_rad = q_;
  m.qd_a_radps = qd_;
  m.tau_m_Nm = tau_meas_;
  m.in_contact = false;  // no ground truth on a real robot
  // The board's sample of frame k was measured imu.delay_ms earlier (its counter says it is new,
  // not when it was taken): stamped k - delay, as the sim backend stamps its delayed samples.
  // Before the first one can have arrived none is due.
  const std::int64_t kd = k - imu_delay_;
  m.imu = last_.ok && last_.imu_fresh && kd >= 0;
  m.imu_lost = kd >= 0 && !m.imu;   // one IMU sample per cycle is due
  if (m.imu) {
    m.imu_k = kd;
    for (int i = 0; i < 3; ++i) {
      m.f_S_mps2[i] = last_.imu.acc_mps2[i];
      m.omega_S_radps[i] = last_.imu.gyro_radps[i];
    }
  }
}

void EthercatBackend::finish_sample(std::int64_t) {
  if (!stopping_ || disabled_) return;
  // Quick stop, then disable once every drive has come to switch on disabled (or faulted).
  ++stop_cycles_;
  bool done = last_.ok;
  for (const auto& d : hw_.drives) {
    const DriveState st = last_.state[d.joint];
    done = done && (st == DriveState::SwitchOnDisabled || st == DriveState::Fault);
  }
  if (done || stop_cycles_ >= kQuickStopCycles) {
    master_.request(DriveRequest::Disable);
    disabled_ = true;
  }
}

void EthercatBackend::quick_stop(const char* reason) {
  if (stopping_ || !started_) return;
  stopping_ = true;
  stop_cycles_ = 0;
  master_.request(DriveRequest::QuickStop);  // goes out with the next frame (master.cpp)
  // The drives no longer follow torques: from now on this is a fault (docs/hardware.md, "Hard
  // stops and the backend"); a fault of our own keeps its first reason.
  fault("drives quick-stopped (%s)", reason && reason[0] ? reason : "stop requested");
}

}  // namespace reflex::ethercat
