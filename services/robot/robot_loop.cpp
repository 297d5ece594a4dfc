#include "robot_loop.h"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <stdexcept>

#include "reflex/core/safety.h"

namespace reflex::robot {

using core::kDegToRad;
using reflex::safety_cmd_t;
using reflex::status_t;

std::unique_ptr<core::Trajectory> make_trajectory(const ScenarioConfig& sc, const core::Model& model) {
  const TrajectoryConfig& t = sc.trajectory;
  std::unique_ptr<core::Trajectory> traj;
  core::MotionLimits lim = t.limits;
  if (t.type == "rectangle") {
    const Vec2 c = t.center_m, h = 0.5 * t.size_m;
    const double sx[4] = {-1, 1, 1, -1}, sy[4] = {-1, -1, 1, 1};
    std::vector<Vec3> wp;
    for (int i = 0; i < 4; ++i)
      wp.emplace_back(c[0] + sx[i] * h[0], c[1] + sy[i] * h[1], t.corner_phi_deg[i] * kDegToRad);
    traj = std::make_unique<core::WaypointTrajectory>(wp, lim, true, t.laps, t.dwell_s, t.start_dwell_s);
  } else if (t.type == "p2p" || t.type == "hold") {
    if (sc.approach_speed_mps > 0.0) lim.max_speed_mps = sc.approach_speed_mps;
    std::vector<Vec3> wp;
    const std::size_t n = t.type == "hold" ? 3 : t.waypoints.size();
    for (std::size_t i = 0; i + 2 < n; i += 3) {
      wp.emplace_back(t.waypoints[i], t.waypoints[i + 1], t.waypoints[i + 2] * kDegToRad);
    }
    traj = std::make_unique<core::WaypointTrajectory>(wp, lim, false, 1, t.dwell_s, t.start_dwell_s);
  } else {
    traj = std::make_unique<core::FourierTrajectory>(t.fourier, lim);
  }
  // Checked on the grid the robot samples it at.
  std::string why = core::check_trajectory(model, *traj, sc.sample_period_s);
  // Explicit Fourier coefficients are used unscaled: refuse them beyond the motion limits.
  if (why.empty() && t.type == "fourier" && !t.fourier.sin_coeffs.empty())
    why = core::check_motion_limits(*traj, lim, sc.sample_period_s);
  if (!why.empty())
    throw std::runtime_error(sc.file + ": trajectory (" + t.type + ") refused: " + why);
  return traj;
}

const char* validate_safety_cmd(const safety_cmd_t& c, const ReactionConfig& rc) {
  if (c.mode < safety_cmd_t::RUN || c.mode > safety_cmd_t::HOLD) return "unknown mode";
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(c.direction[i]) || !std::isfinite(c.distance[i])) return "non-finite value";
  if (c.mode == safety_cmd_t::RETRACT || c.mode == safety_cmd_t::RELEASE) {
    const double n = std::sqrt(c.direction[0] * c.direction[0] + c.direction[1] * c.direction[1] +
                               c.direction[2] * c.direction[2]);
    if (n < 0.9 || n > 1.1) return "direction is not a unit vector";
    for (int i = 0; i < 3; ++i)
      if (c.distance[i] < 0.0 || c.distance[i] > rc.max_distance[i]) return "distance out of range";
  }
  return nullptr;
}

RobotLoop::RobotLoop(const LoopOptions& opt, Backend& backend, lcm::LCM& lcm)
    : opt_(opt),
      backend_(backend),
      lcm_(lcm),
      clock_(opt.scenario.sample_period_s),
      model_(opt.robot),
      traj_(make_trajectory(opt.scenario, model_)),
      ctrl_(model_, opt.scenario.controller),
      status_(lcm, "bridge") {
  // The status service name is "bridge" whatever the backend: the safety and the tools watch the
  // robot side under that name (and it signs as Source::kBridge).
  const ScenarioConfig& sc = opt_.scenario;
  motion_ = std::make_unique<Motion>(model_, *traj_, sc.reaction);
  c_samples_ = status_.add_counter("samples");
  c_cmds_ = status_.add_counter("safety_cmds");
  c_malformed_ = status_.add_counter("malformed_msgs");
  c_bad_ = status_.add_counter("rejected_cmds");
  c_late_ = status_.add_counter("late_answers");
  c_latched_early_ = status_.add_counter("latched_stops_out_of_turn");
  c_missing_ = status_.add_counter("missing_answers");
  c_watchdog_ = status_.add_counter("watchdog_stops");
  c_saturated_ = status_.add_counter("torque_saturated");
  c_contact_samples_ = status_.add_counter("contact_samples");
  c_imu_dropped_ = status_.add_counter("imu_dropped");
  c_rtt_n_ = status_.add_counter("answer_rtt_n");
  c_rtt_p50_ = status_.add_counter("answer_rtt_p50_us");
  c_rtt_p99_ = status_.add_counter("answer_rtt_p99_us");
  c_rtt_max_ = status_.add_counter("answer_rtt_max_us");
  c_rtt_1ms_ = status_.add_counter("answer_rtt_within_1ms");
  c_backend_faults_ = status_.add_counter("backend_faults");
  joints_pub_seq_.fill(-1);
  truth_msg_.bodies.reserve(16);
  BackendStart bs;
  bs.sample_period_s = clock_.period_s();
  bs.x0_E = traj_->start();
  backend_.start(bs);
  service::subscribe(lcm_, service::channel::kSafety, &RobotLoop::on_safety, this)
      ->setQueueCapacity(service::kSampleQueueCapacity);
}

std::int64_t RobotLoop::counter(const std::string& name) const {
  const reflex::status_t& m = status_.msg();
  for (std::size_t i = 0; i < m.counter_names.size(); ++i)
    if (m.counter_names[i] == name) return m.counter_values[i];
  return -1;
}

void RobotLoop::update_rtt_counters() {
  status_.set_counter(c_rtt_n_, answer_rtt_.count());
  status_.set_counter(c_rtt_p50_, answer_rtt_.quantile_us(0.50));
  status_.set_counter(c_rtt_p99_, answer_rtt_.quantile_us(0.99));
  status_.set_counter(c_rtt_max_, answer_rtt_.max_us());
  status_.set_counter(c_rtt_1ms_, answer_rtt_.count_within(1000));
}

void RobotLoop::set_state(std::int8_t st, const std::string& detail) { status_.set_state(st, detail); }

void RobotLoop::stop_hard(MotionMode cause, const std::string& detail, std::int8_t state) {
  motion_->command(cause, Vec3::Zero(), clock_.t(k_ + 1));
  backend_.quick_stop(detail.c_str());
  set_state(state, detail);
}

void RobotLoop::on_safety(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  safety_cmd_t c;
  if (!service::decode(rbuf, c)) {
    status_.inc(c_malformed_);
    return;
  }
  status_.inc(c_cmds_);
  if (c.answers_seq >= 0) {
    const std::size_t slot = static_cast<std::size_t>(c.answers_seq % kPubRing);
    if (joints_pub_seq_[slot] == c.answers_seq) {
      answer_rtt_.record(service::mono_us() - joints_pub_mono_us_[slot]);
      joints_pub_seq_[slot] = -1;  // first answer only
    }
  }
  const double t_next = clock_.t(k_ + 1);  // the command takes effect at the next sample
  // A latched STOP is obeyed whatever sample it answers (only the safety's authenticated commands
  // reach this handler): the safety's own deadline answers the oldest unanswered sample, or on a
  // silent joints stream the next one, and holding it back for its turn only stops the robot later.
  const bool latched_stop = c.latched && c.mode == safety_cmd_t::STOP && c.answers_seq >= 0 &&
                            c.answers_seq <= k_ + 1;
  if (latched_stop && c.answers_seq != k_) {
    const MotionMode m = motion_->mode();
    if (m != MotionMode::kRun && m != MotionMode::kRetract && m != MotionMode::kRelease)
      return;  // already braking or at rest (STOP, HOLD, watchdog, fault)
    status_.inc(c_latched_early_);
  } else if (opt_.lockstep) {
    if (c.answers_seq != k_) {
      status_.inc(c_late_);
      return;
    }
    if (answered_) return;  // duplicate answer
    answered_ = true;
  } else if (c.answers_seq > k_ || c.answers_seq <= last_answered_seq_) {
    // Realtime: only an answer to a sample published here, newer than the one applied last. (Only
    // the safety service's authenticated commands reach this handler at all.)
    status_.inc(c_late_);
    return;
  }
  if (const char* why = validate_safety_cmd(c, opt_.scenario.reaction)) {
    status_.inc(c_bad_);
    char buf[160];
    std::snprintf(buf, sizeof buf, "rejected safety command (seq %lld, answers %lld): %s; stopping",
                  static_cast<long long>(c.seq), static_cast<long long>(c.answers_seq), why);
    stop_hard(MotionMode::kFault, buf, status_t::FAULT);
    return;
  }
  last_valid_cmd_t_ = clock_.t(k_);
  last_answered_seq_ = std::max(last_answered_seq_, c.answers_seq);
  // After a backend fault the robot stays stopped: answers are still taken (they keep the
  // lockstep turn and the watchdog fed) but no longer move it.
  if (backend_fault_) return;
  const MotionMode prev_mode = motion_->mode();
  Vec3 delta;
  for (int i = 0; i < 3; ++i) delta[i] = c.direction[i] * c.distance[i];
  motion_->command(motion_mode(c.mode), delta, t_next);
  if (motion_->mode() != prev_mode) {
    if (c.mode == safety_cmd_t::RUN) {
      set_state(status_t::OK, "running " + opt_.scenario.name + ": resumed on RUN");
    } else {
      set_state(status_t::STOPPED, std::string(core::safety_mode_name(static_cast<core::SafetyMode>(c.mode))) + " by safety (answers seq " +
                                       std::to_string(c.answers_seq) + "): " + c.reason);
    }
  }
}

void RobotLoop::publish_truth(std::int64_t k) {
  if (!backend_.has_truth()) return;
  reflex::truth_t& m = truth_msg_;
  m.utime = clock_.utime(k);
  m.seq = k;
  backend_.truth(k, m);
  m.publish_mono_us = service::mono_us();
  service::publish_encoded(lcm_, service::channel::kTruth, m, pub_buf_);
}

void RobotLoop::sample(std::int64_t k) {
  const double t = clock_.t(k);
  Vec3 x, xd, tau;
  backend_.platform_state(k, x, xd);
  motion_->reference(t, ref_);
  const core::ControlStatus cs = ctrl_.compute(x, xd, ref_, ws_, tau);
  if (cs == core::ControlStatus::kSaturated) status_.inc(c_saturated_);
  backend_.apply_torques(k, tau);
  backend_.measure(k, meas_);
  if (meas_.in_contact) status_.inc(c_contact_samples_);

  // Publication order: IMU, joints, truth (design: the IMU of the sample precedes its joints).
  if (meas_.imu_lost) status_.inc(c_imu_dropped_);
  if (meas_.imu) {
    imu_msg_.utime = clock_.utime(meas_.imu_k);
    imu_msg_.seq = meas_.imu_k;
    for (int i = 0; i < 3; ++i) {
      imu_msg_.f_S_mps2[i] = meas_.f_S_mps2[i];
      imu_msg_.omega_S_radps[i] = meas_.omega_S_radps[i];
    }
    imu_msg_.publish_mono_us = service::mono_us();
    service::publish_encoded(lcm_, service::channel::kImu, imu_msg_, pub_buf_);
  }
  joints_msg_.utime = clock_.utime(k);
  joints_msg_.seq = k;
  for (int i = 0; i < 3; ++i) {
    joints_msg_.q_a_rad[i] = meas_.q_a_rad[i];
    joints_msg_.qd_a_radps[i] = meas_.qd_a_radps[i];
    joints_msg_.tau_m_Nm[i] = meas_.tau_m_Nm[i];
  }
  joints_msg_.publish_mono_us = service::mono_us();
  service::publish_encoded(lcm_, service::channel::kJoints, joints_msg_, pub_buf_);
  joints_pub_mono_us_[static_cast<std::size_t>(k % kPubRing)] = joints_msg_.publish_mono_us;
  joints_pub_seq_[static_cast<std::size_t>(k % kPubRing)] = k;
  status_.inc(c_samples_);
  status_.set_utime(clock_.utime(k));
}

void RobotLoop::check_backend(double t_next) {
  if (backend_fault_) return;
  const BackendStatus bs = backend_.status();
  if (!bs.fault) return;
  backend_fault_ = true;
  status_.inc(c_backend_faults_);
  char buf[240];
  std::snprintf(buf, sizeof buf, "backend %s fault at sample %lld: %s; stopping", backend_.name(),
                static_cast<long long>(k_), bs.reason && bs.reason[0] ? bs.reason : "(no reason given)");
  motion_->command(MotionMode::kFault, Vec3::Zero(), t_next);
  backend_.quick_stop(buf);
  set_state(status_t::FAULT, buf);
}

int RobotLoop::run() {
  const ScenarioConfig& sc = opt_.scenario;
  const std::int64_t n_samples = clock_.sample_at(sc.duration_s);
  const std::int64_t period_us = clock_.period_us(), period_ns = clock_.period_ns();
  // Realtime: the answer is waited for during 60 % of the period before the rest of the sample;
  // the last poll ends this long before the deadline, the remainder is slept exactly.
  const std::int64_t answer_wait_us = period_us * 6 / 10;
  const std::int64_t wake_margin_us = std::min<std::int64_t>(150, period_us / 4);
  const std::int64_t wall0 = service::mono_us();
  std::int64_t last_answer_wall = wall0;
  bool answers_missing = false;
  set_state(status_t::OK, "running " + sc.name + (opt_.lockstep ? " (lockstep)" : " (realtime)"));
  status_.publish();
  timespec next{};
  clock_gettime(CLOCK_MONOTONIC, &next);
  for (k_ = 0; k_ < n_samples; ++k_) {
    if (service::stop_requested()) break;
    const std::int64_t c0 = service::mono_us();
    if (opt_.max_runtime_s > 0 && c0 - wall0 > opt_.max_runtime_s * 1e6) break;
    answered_ = false;
    sample(k_);
    if (!opt_.lockstep) {
      // Realtime: take the answer first, then the truth and the rest of the sample: work done
      // before the poll would run while the stages wait for the CPU (on the pinned real-time
      // pipeline the bridge has the top priority, tools' rtprio) and delay the answer by that
      // much. (Lockstep overlaps that work with the round trip instead.)
      const std::int64_t wait_until = c0 + answer_wait_us;
      for (std::int64_t now = service::mono_us(); !answered_k() && now < wait_until;
           now = service::mono_us())
        if (!service::poll(lcm_, wait_until - now)) break;
    }
    // The rest of the sample does not depend on the answer.
    publish_truth(k_);
    backend_.finish_sample(k_);
    status_.cycle_time(static_cast<double>(service::mono_us() - c0));

    if (opt_.lockstep) {
      const double wait_ms = answers_missing ? sc.lockstep.missing_wait_ms : sc.lockstep.first_wait_ms;
      const std::int64_t deadline = service::mono_us() + static_cast<std::int64_t>(wait_ms * 1000.0);
      // Spin briefly before blocking: the answer usually comes within a round trip (~0.1 ms),
      // and a blocking wait adds a scheduler wake-up to every sample.
      const std::int64_t spin_until = service::mono_us() + static_cast<std::int64_t>(sc.lockstep.spin_us);
      for (;;) {
        const std::int64_t now = service::mono_us();
        if (answered_ || now >= deadline) break;
        if (!service::poll(lcm_, now < spin_until ? 0 : deadline - now)) break;
      }
      const std::int64_t now = service::mono_us();
      if (answered_) {
        last_answer_wall = now;
        answers_missing = false;
      } else {
        status_.inc(c_missing_);
        answers_missing = true;
        if (now - last_answer_wall > sc.lockstep.total_timeout_s * 1e6) {
          char buf[256];
          std::snprintf(buf, sizeof buf,
                        "lockstep: no answer on %s (safety_cmd_t with answers_seq=%lld) for %.1f s "
                        "of wall time; ending the run",
                        service::channel::kSafety, static_cast<long long>(k_),
                        sc.lockstep.total_timeout_s);
          std::cerr << opt_.program << ": " << buf << "\n";
          set_state(status_t::FAULT, buf);
          status_.publish();
          return 1;
        }
      }
    } else {
      // Realtime: handle traffic until the next deadline (absolute: no drift), then sleep to it.
      next.tv_nsec += period_ns;
      while (next.tv_nsec >= 1000000000) {
        next.tv_nsec -= 1000000000;
        ++next.tv_sec;
      }
      const std::int64_t deadline =
          static_cast<std::int64_t>(next.tv_sec) * 1000000 + next.tv_nsec / 1000;
      std::int64_t now = service::mono_us();
      if (now > deadline) {
        status_.overrun();
        if (now - deadline > 10 * period_us) {  // far behind: re-anchor instead of bursting
          clock_gettime(CLOCK_MONOTONIC, &next);
        }
      }
      while ((now = service::mono_us()) < deadline - wake_margin_us)
        if (!service::poll(lcm_, deadline - wake_margin_us - now)) break;
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
      while (lcm_.handleTimeout(0) > 0) {
      }
    }

    const double t_next = clock_.t(k_ + 1);
    check_backend(t_next);
    // Robot-side watchdog in sample time.
    // (Not after a hard stop of a fault: the robot brakes already, and the FAULT with its reason
    // must not turn into a watchdog STOPPED.)
    if (motion_->moving() && motion_->mode() != MotionMode::kWatchdog && motion_->mode() != MotionMode::kFault &&
        t_next - last_valid_cmd_t_ > sc.watchdog_ms * 1e-3 + 1e-9) {
      status_.inc(c_watchdog_);
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "watchdog: no valid safety command for %.0f ms of sample time (last answered "
                    "seq %lld); stopping",
                    sc.watchdog_ms, static_cast<long long>(last_answered_seq_));
      stop_hard(MotionMode::kWatchdog, buf, status_t::STOPPED);
    }
    if (motion_->note()[0] != '\0' && status_.msg().detail.find(motion_->note()) == std::string::npos)
      set_state(status_.state(), status_.msg().detail + "; " + motion_->note());
    if (k_ % 100 == 0) update_rtt_counters();  // a 4000-bin scan: not every sample
    // The robot's end of the loop is past the answer: a due status goes out here.
    status_.maybe_publish(service::mono_us());
    status_.publish_if_due();
  }
  update_rtt_counters();
  set_state(status_.state() == status_t::OK ? status_t::STOPPED : status_.state(),
            status_.msg().detail + " | run ended at sample " + std::to_string(k_));
  status_.publish();
  return 0;
}

}  // namespace reflex::robot
