#include "bridge.h"

#include "reflex/core/safety.h"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <stdexcept>

namespace reflex::bridge {

using core::kDegToRad;
using reflex::safety_cmd_t;
using reflex::status_t;

core::RobotConfig simulated_model_config(const core::RobotConfig& robot) {
  core::RobotConfig c = robot;
  // th1, th3 at the mean link-1 length, as the robot-file loader derives them (Model::chain_kappa
  // gives each chain its own).
  c.dynamics.inertial = core::minimal_inertial(robot.mass, robot.com, robot.mean_l1_m());
  return c;
}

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
  std::string why = core::check_trajectory(model, *traj);
  // Explicit Fourier coefficients are used unscaled: refuse them beyond the motion limits.
  if (why.empty() && t.type == "fourier" && !t.fourier.sin_coeffs.empty())
    why = core::check_motion_limits(*traj, lim);
  if (!why.empty())
    throw std::runtime_error(sc.file + ": trajectory (" + t.type + ") refused: " + why);
  return traj;
}

Vec3 contact_wrench_x(const core::Model& model, const SampleTruth& tr, core::Workspace& ws) {
  // Eq. (2): F_ext,x = sum_c J_{x_C,x}^T [f_c; 0] at the touching points.
  Vec3 F = Vec3::Zero();
  if (tr.n_contacts == 0 || !model.kinematics(tr.x, tr.xd, ws)) return F;
  for (int c = 0; c < tr.n_contacts; ++c) {
    const ContactInfo& ci = tr.contacts[c];
    const core::BodyRef b = body_ref(ci.body);
    Vec2 origin;
    double ang;
    if (b.kind == core::BodyRef::kPlatform) {
      origin = tr.x.head<2>();
      ang = tr.x[2];
    } else if (b.kind == core::BodyRef::kLink1) {
      origin = model.config().chains[b.chain].base_m;
      ang = ws.alpha[b.chain];
    } else {
      origin = ws.B[b.chain];
      ang = ws.beta[b.chain];
    }
    // Contact point in the body frame (link: along / across the link from its proximal joint).
    const double cs = std::cos(ang), sn = std::sin(ang);
    const Vec2 d = ci.point_m - origin;
    const Vec2 p_body(cs * d.x() + sn * d.y(), -sn * d.x() + cs * d.y());
    const core::Mat3 J = model.contact_jacobian(ws, b, p_body);
    F += J.transpose() * Vec3(ci.force_N[0], ci.force_N[1], 0.0);
  }
  return F;
}

Bridge::Bridge(const BridgeOptions& opt, lcm::LCM& lcm)
    : opt_(opt),
      lcm_(lcm),
      model_(simulated_model_config(opt.robot)),
      traj_(make_trajectory(opt.scenario, model_)),
      ctrl_(model_, opt.scenario.controller),
      enc_(opt.scenario.sim.encoder, core::derive_seed(opt.scenario.seed, 1)),
      torque_(opt.scenario.sim.torque, core::derive_seed(opt.scenario.seed, 2)),
      imu_(opt.scenario.sim.imu.noise, core::derive_seed(opt.scenario.seed, 3)),
      imu_delay_(opt.scenario.sim.imu.delay_ms),
      status_(lcm, "bridge") {
  const ScenarioConfig& sc = opt_.scenario;
  sim_ = std::make_unique<Sim>(opt_.robot, sc.sim, sc.obstacle, traj_->start());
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
  joints_pub_seq_.fill(-1);
  const FaultConfig& fc = sc.sim.faults;
  for (std::size_t i = 0; i < fc.imu_drop_start_s.size(); ++i) {
    const std::int64_t k0 = std::llround(fc.imu_drop_start_s[i] * 1000.0);
    imu_drops_.emplace_back(k0, k0 + std::llround(fc.imu_drop_ms[i]));
  }
  for (double t : fc.nan_imu_s) nan_imu_k_.push_back(std::llround(t * 1000.0));
  for (double t : fc.nan_joints_s) nan_joints_k_.push_back(std::llround(t * 1000.0));
  for (double t : fc.nan_encoders_s) nan_encoders_k_.push_back(std::llround(t * 1000.0));
  service::subscribe(lcm_, service::channel::kSafety, &Bridge::on_safety, this)
      ->setQueueCapacity(service::kSampleQueueCapacity);
  truth_msg_.bodies.reserve(kNumBodies);
}

void Bridge::update_rtt_counters() {
  status_.set_counter(c_rtt_n_, answer_rtt_.count());
  status_.set_counter(c_rtt_p50_, answer_rtt_.quantile_us(0.50));
  status_.set_counter(c_rtt_p99_, answer_rtt_.quantile_us(0.99));
  status_.set_counter(c_rtt_max_, answer_rtt_.max_us());
  status_.set_counter(c_rtt_1ms_, answer_rtt_.count_within(1000));
}

void Bridge::set_state(std::int8_t st, const std::string& detail) { status_.set_state(st, detail); }

bool Bridge::imu_dropped(std::int64_t k) const {
  for (const auto& d : imu_drops_)
    if (k >= d.first && k < d.second) return true;
  return false;
}

const char* Bridge::validate(const safety_cmd_t& c) const {
  if (c.mode < safety_cmd_t::RUN || c.mode > safety_cmd_t::HOLD) return "unknown mode";
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(c.direction[i]) || !std::isfinite(c.distance[i])) return "non-finite value";
  if (c.mode == safety_cmd_t::RETRACT || c.mode == safety_cmd_t::RELEASE) {
    const double n = std::sqrt(c.direction[0] * c.direction[0] + c.direction[1] * c.direction[1] +
                               c.direction[2] * c.direction[2]);
    if (n < 0.9 || n > 1.1) return "direction is not a unit vector";
    for (int i = 0; i < 3; ++i)
      if (c.distance[i] < 0.0 || c.distance[i] > opt_.scenario.reaction.max_distance[i])
        return "distance out of range";
  }
  return nullptr;
}

void Bridge::on_safety(const lcm::ReceiveBuffer* rbuf, const std::string&) {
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
  const double t_next = (k_ + 1) * 1e-3;  // the command takes effect at the next sample
  // A latched STOP is obeyed whatever sample it answers (only the safety's authenticated commands
  // reach this handler): the safety's own deadline answers the oldest unanswered sample, or on a
  // silent joints stream the next one, and holding it back for its turn only stops the robot later.
  const bool latched_stop = c.latched && c.mode == safety_cmd_t::STOP && c.answers_seq >= 0 &&
                            c.answers_seq <= k_ + 1;
  if (latched_stop && c.answers_seq != k_) {
    const int m = motion_->mode();
    if (m != safety_cmd_t::RUN && m != safety_cmd_t::RETRACT && m != safety_cmd_t::RELEASE)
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
  if (const char* why = validate(c)) {
    status_.inc(c_bad_);
    motion_->command(kModeFault, Vec3::Zero(), t_next);
    char buf[160];
    std::snprintf(buf, sizeof buf, "rejected safety command (seq %lld, answers %lld): %s; stopping",
                  static_cast<long long>(c.seq), static_cast<long long>(c.answers_seq), why);
    set_state(status_t::FAULT, buf);
    return;
  }
  last_valid_cmd_t_ = k_ * 1e-3;
  last_answered_seq_ = std::max(last_answered_seq_, c.answers_seq);
  const int prev_mode = motion_->mode();
  Vec3 delta;
  for (int i = 0; i < 3; ++i) delta[i] = c.direction[i] * c.distance[i];
  motion_->command(c.mode, delta, t_next);
  if (motion_->mode() != prev_mode) {
    if (c.mode == safety_cmd_t::RUN) {
      set_state(status_t::OK, "running " + opt_.scenario.name + ": resumed on RUN");
    } else {
      set_state(status_t::STOPPED, std::string(core::safety_mode_name(static_cast<core::SafetyMode>(c.mode))) + " by safety (answers seq " +
                                       std::to_string(c.answers_seq) + "): " + c.reason);
    }
  }
}

void Bridge::publish_truth(std::int64_t k, const SampleTruth& tr) {
  reflex::truth_t& m = truth_msg_;
  m.utime = k * 1000;
  m.seq = k;
  for (int i = 0; i < 3; ++i) {
    m.x_E[i] = tr.x[i];
    m.xd_E[i] = tr.xd[i];
    m.xdd_E[i] = tr.xdd[i];
    m.q_a_rad[i] = tr.q_a[i];
    m.tau_m_Nm[i] = tr.tau_m[i];
  }
  const Vec3 F = contact_wrench_x(model_, tr, ws_truth_);
  for (int i = 0; i < 3; ++i) m.wrench_ext_x[i] = F[i];
  m.contact_force_n = tr.contact_force_n;
  m.contact_force_window_n = tr.contact_force_window_n;
  m.bodies.resize(0);
  for (int b = 0; b < kNumBodies; ++b)
    if (tr.body_mask & (1u << b)) m.bodies.emplace_back(body_name(b));
  m.n_bodies = static_cast<std::int16_t>(m.bodies.size());
  m.loop_closure_err_m = tr.loop_closure_err_m;
  m.publish_mono_us = service::mono_us();
  service::publish_encoded(lcm_, service::channel::kTruth, m, pub_buf_);
}

void Bridge::sample(std::int64_t k) {
  const double t = k * 1e-3;
  Vec3 x, xd, tau;
  sim_->platform_state(x, xd);
  motion_->reference(t, ref_);
  const core::ControlStatus cs = ctrl_.compute(x, xd, ref_, ws_, tau);
  if (cs == core::ControlStatus::kSaturated) status_.inc(c_saturated_);
  sim_->finish_sample();  // normally done while waiting for the previous answer
  sim_->begin_sample(tau, truth_);
  if (truth_.n_contacts > 0) status_.inc(c_contact_samples_);

  // Measurements of sample k.
  const Vec3 q = enc_.measure(truth_.q_a);
  const Vec3 qd = k == 0 ? Vec3::Zero() : Vec3((q - q_prev_) / 1e-3);
  q_prev_ = q;
  const Vec3 tau_meas = torque_.measure(truth_.tau_m);
  ImuSample s;
  s.k = k;
  imu_.measure(truth_.f_S, truth_.omega_S, s.f, s.w);
  imu_delay_.push(s);

  // Publication order: IMU, joints, truth (design: the IMU of the sample precedes its joints).
  ImuSample out;
  const bool have_imu = imu_delay_.delayed(out);
  if (have_imu && imu_dropped(out.k)) {
    status_.inc(c_imu_dropped_);  // fault drill: measured, never sent
  } else if (have_imu) {
    imu_msg_.utime = out.k * 1000;
    imu_msg_.seq = out.k;
    for (int i = 0; i < 3; ++i) {
      imu_msg_.f_S_mps2[i] = out.f[i];
      imu_msg_.omega_S_radps[i] = out.w[i];
    }
    if (std::find(nan_imu_k_.begin(), nan_imu_k_.end(), out.k) != nan_imu_k_.end()) {
      imu_msg_.f_S_mps2[0] = imu_msg_.omega_S_radps[0] = std::nan("");  // fault drill
    }
    imu_msg_.publish_mono_us = service::mono_us();
    service::publish_encoded(lcm_, service::channel::kImu, imu_msg_, pub_buf_);
  }
  joints_msg_.utime = k * 1000;
  joints_msg_.seq = k;
  for (int i = 0; i < 3; ++i) {
    joints_msg_.q_a_rad[i] = q[i];
    joints_msg_.qd_a_radps[i] = qd[i];
    joints_msg_.tau_m_Nm[i] = tau_meas[i];
  }
  const bool nan_joints = std::find(nan_joints_k_.begin(), nan_joints_k_.end(), k) != nan_joints_k_.end();
  if (nan_joints || std::find(nan_encoders_k_.begin(), nan_encoders_k_.end(), k) != nan_encoders_k_.end()) {
    joints_msg_.q_a_rad[0] = joints_msg_.qd_a_radps[0] = std::nan("");  // fault drill
    if (nan_joints) joints_msg_.tau_m_Nm[0] = std::nan("");             // encoders: torques finite
  }
  joints_msg_.publish_mono_us = service::mono_us();
  service::publish_encoded(lcm_, service::channel::kJoints, joints_msg_, pub_buf_);
  joints_pub_mono_us_[static_cast<std::size_t>(k % kPubRing)] = joints_msg_.publish_mono_us;
  joints_pub_seq_[static_cast<std::size_t>(k % kPubRing)] = k;
  status_.inc(c_samples_);
  status_.set_utime(k * 1000);
}

int Bridge::run() {
  const ScenarioConfig& sc = opt_.scenario;
  const std::int64_t n_samples = static_cast<std::int64_t>(std::llround(sc.duration_s * 1000.0));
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
      // Realtime: take the answer first, then the truth and the remaining substeps: work done
      // before the poll would run while the stages wait for the CPU (on the pinned real-time
      // pipeline the bridge has the top priority, tools' rtprio) and delay the answer by that
      // much. (Lockstep overlaps that work with the round trip instead.)
      const std::int64_t wait_until = c0 + 600;
      for (std::int64_t now = service::mono_us(); !answered_k() && now < wait_until;
           now = service::mono_us())
        if (!service::poll(lcm_, wait_until - now)) break;
    }
    // The rest of the sample does not depend on the answer.
    publish_truth(k_, truth_);
    sim_->finish_sample();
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
      // Realtime: handle traffic until the next 1 ms deadline, then sleep to it exactly.
      next.tv_nsec += 1000000;
      if (next.tv_nsec >= 1000000000) {
        next.tv_nsec -= 1000000000;
        ++next.tv_sec;
      }
      const std::int64_t deadline =
          static_cast<std::int64_t>(next.tv_sec) * 1000000 + next.tv_nsec / 1000;
      std::int64_t now = service::mono_us();
      if (now > deadline) {
        status_.overrun();
        if (now - deadline > 10000) {  // far behind: re-anchor instead of bursting
          clock_gettime(CLOCK_MONOTONIC, &next);
        }
      }
      while ((now = service::mono_us()) < deadline - 150)
        if (!service::poll(lcm_, deadline - 150 - now)) break;
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
      while (lcm_.handleTimeout(0) > 0) {
      }
    }

    // Robot-side watchdog in sample time.
    const double t_next = (k_ + 1) * 1e-3;
    if (motion_->moving() && motion_->mode() != kModeWatchdog &&
        t_next - last_valid_cmd_t_ > sc.watchdog_ms * 1e-3 + 1e-9) {
      motion_->command(kModeWatchdog, Vec3::Zero(), t_next);
      status_.inc(c_watchdog_);
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "watchdog: no valid safety command for %.0f ms of sample time (last answered "
                    "seq %lld); stopping",
                    sc.watchdog_ms, static_cast<long long>(last_answered_seq_));
      set_state(status_t::STOPPED, buf);
    }
    if (motion_->note()[0] != '\0' && status_.msg().detail.find(motion_->note()) == std::string::npos)
      set_state(status_.state(), status_.msg().detail + "; " + motion_->note());
    if (k_ % 100 == 0) update_rtt_counters();  // a 4000-bin scan: not every sample
    // The bridge's end of the loop is past the answer: a due status goes out here.
    status_.maybe_publish(service::mono_us());
    status_.publish_if_due();
  }
  update_rtt_counters();
  set_state(status_.state() == status_t::OK ? status_t::STOPPED : status_.state(),
            status_.msg().detail + " | run ended at sample " + std::to_string(k_));
  status_.publish();
  return 0;
}

}  // namespace reflex::bridge
