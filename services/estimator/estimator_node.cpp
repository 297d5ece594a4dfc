#include "estimator_node.h"

#include <cmath>

namespace reflex::estimator {

EstimatorNode::EstimatorNode(lcm::LCM& lcm, const core::RobotConfig& robot,
                             const ServiceConfig& cfg)
    : lcm_(lcm),
      cfg_(cfg),
      est_(robot, cfg.est),
      status_(lcm, "estimator"),
      joints_guard_(cfg.window),
      imu_guard_(cfg.window) {
  c_samples_ = status_.add_counter("samples");
  c_imu_ = status_.add_counter("imu_samples");
  c_imu_fused_ = status_.add_counter("imu_fused");
  c_gaps_ = status_.add_counter("seq_gaps");
  c_nonfinite_ = status_.add_counter("nonfinite_rejected");
  c_stale_ = status_.add_counter("stale");
  c_malformed_ = status_.add_counter("malformed");
  c_unpaired_ = status_.add_counter("imu_unpaired");
  c_fk_ = status_.add_counter("fk_failures");
  c_rejected_ = status_.add_counter("ekf_updates_rejected");
  c_reinit_ = status_.add_counter("filter_inits");
  c_refilter_ = status_.add_counter("refilter_steps");
  c_published_ = status_.add_counter("published");
  c_input_stale_ = status_.add_counter("input_too_old");
  c_imu_gaps_ = status_.add_counter("imu_seq_gaps");
  c_imu_gap_events_ = status_.add_counter("imu_gap_events");
  c_imu_gap_max_ = status_.add_counter("imu_gap_max");
  const char* kinds[] = {"duplicates", "out_of_order", "implausible", "restarts", "second_stream"};
  for (int i = 0; i < 5; ++i) {
    c_jg_[i] = status_.add_counter(std::string("joints_") + kinds[i]);
    c_ig_[i] = status_.add_counter(std::string("imu_") + kinds[i]);
  }
  text_.reserve(1280);
  status_.set_state(reflex::status_t::STARTING, detail_);

  // (static const members of the generated type: read as values, never bound to a reference)
  state_.filter_kind = est_.filter_kind() == core::FilterKind::kUkf ? std::int8_t{reflex::state_t::UKF}
                                                                     : std::int8_t{reflex::state_t::EKF};
  state_.n_states = static_cast<std::int8_t>(est_.n_states());
  state_.p_diag.assign(state_.n_states, 0.0);
  buf_.resize(static_cast<std::size_t>(state_.getEncodedSize()) + 64);

  service::subscribe(lcm_, service::channel::kJoints, &EstimatorNode::on_joints, this)
      ->setQueueCapacity(service::kSampleQueueCapacity);
  service::subscribe(lcm_, service::channel::kImu, &EstimatorNode::on_imu, this)
      ->setQueueCapacity(service::kSampleQueueCapacity);
}

void EstimatorNode::set_state(std::int8_t state, const char* detail) {
  if (state == state_code_ && detail == detail_) return;  // static strings: compare pointers
  state_code_ = state;
  detail_ = detail;
  status_.set_state(state, detail);
}

core::StreamVerdict EstimatorNode::check_stream(core::StreamGuard& guard, std::int64_t seq,
                                                std::int64_t utime, std::int64_t now_us) {
  const core::StreamVerdict v = guard.check(seq, utime);
  const std::int64_t second = joints_guard_.counters().second_stream + imu_guard_.counters().second_stream;
  if (second > second_seen_) {
    second_seen_ = second;
    last_second_mono_us_ = now_us >= 0 ? now_us : service::mono_us();
  }
  return v;
}

bool EstimatorNode::to_core(core::StreamVerdict v, bool finite) {
  const bool in_window = v == core::StreamVerdict::kDuplicate || v == core::StreamVerdict::kOutOfOrder;
  return core::StreamGuard::passes(v) || (!finite && in_window);
}

void EstimatorNode::on_imu(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  if (!service::decode(rbuf, imu_)) {
    ++malformed_;
    return;
  }
  const core::StreamVerdict v = check_stream(imu_guard_, imu_.seq, imu_.utime, -1);
  bool finite = true;
  for (int i = 0; i < 3; ++i)
    finite = finite && std::isfinite(imu_.f_S_mps2[i]) && std::isfinite(imu_.omega_S_radps[i]);
  if (!to_core(v, finite)) return;  // counted by the guard
  core::ImuSample s;
  s.utime_us = imu_.utime;
  s.seq = imu_.seq;
  for (int i = 0; i < 3; ++i) {
    s.f_S_mps2[i] = imu_.f_S_mps2[i];
    s.omega_S_radps[i] = imu_.omega_S_radps[i];
  }
  est_.add_imu(s);
}

void EstimatorNode::on_joints(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  const std::int64_t t0 = service::mono_us();
  if (!service::decode(rbuf, joints_)) {
    ++malformed_;
    return;
  }
  const core::StreamVerdict v = check_stream(joints_guard_, joints_.seq, joints_.utime, t0);
  bool finite = true;
  for (int i = 0; i < 3; ++i)
    finite = finite && std::isfinite(joints_.q_a_rad[i]) && std::isfinite(joints_.qd_a_radps[i]) &&
             std::isfinite(joints_.tau_m_Nm[i]);
  if (!to_core(v, finite)) {
    // Duplicate, old or implausible: no state for it, the filter never sees it.
    tick(t0);
    return;
  }
  if (v == core::StreamVerdict::kRestart) est_.reset();  // a new stream: start anew
  last_joints_mono_us_ = t0;
  core::JointSample s;
  s.utime_us = joints_.utime;
  s.seq = joints_.seq;
  for (int i = 0; i < 3; ++i) {
    s.q_a_rad[i] = joints_.q_a_rad[i];
    s.qd_a_radps[i] = joints_.qd_a_radps[i];
    s.tau_m_Nm[i] = joints_.tau_m_Nm[i];
  }
  const bool ok = est_.process_joints(s, out_);
  // Transport age on the same host's monotonic clock (optional).
  bool too_old = false;
  if (cfg_.max_input_age_ms > 0.0 && joints_.publish_mono_us > 0 &&
      static_cast<double>(t0 - joints_.publish_mono_us) > cfg_.max_input_age_ms * 1e3) {
    too_old = true;
    ++input_stale_;
  }

  state_t& m = state_;
  m.utime = out_.utime_us;
  m.seq = seq_++;
  m.answers_seq = out_.answers_seq;
  m.imu_seq = out_.imu_seq;
  for (int i = 0; i < 3; ++i) {
    m.x_E[i] = out_.x_E[i];
    m.xd_E[i] = out_.xd_E[i];
    m.xdd_ekf[i] = out_.xdd_ekf[i];
    m.xdd_numeric[i] = out_.xdd_numeric[i];
    m.tau_m_Nm[i] = out_.tau_m_Nm[i];
  }
  for (int i = 0; i < m.n_states; ++i) m.p_diag[i] = out_.p_diag[i];
  m.fk_status = static_cast<std::int8_t>(out_.fk_status);
  m.observable = out_.observable;
  m.obs_min_sv = out_.obs_min_sv;
  m.imu_fresh = out_.imu_fresh;
  m.flags = out_.flags | (too_old ? core::kFlagStale : 0);
  m.publish_mono_us = service::mono_us();
  if (service::publish_encoded(lcm_, service::channel::kState, m, buf_)) ++published_;

  last_sample_stale_ = (m.flags & core::kFlagStale) != 0;
  last_sample_bad_ = !ok || out_.fk_status != 0 || !out_.filter_valid;
  status_.set_utime(out_.utime_us);
  status_.cycle_time(static_cast<double>(service::mono_us() - t0));
  est_.evaluate_observability();  // after the state is out: off the pipeline's path
  tick(t0);
}

void EstimatorNode::update_counters() {
  const core::EstimatorCounters& c = est_.counters();
  status_.set_counter(c_samples_, c.samples);
  status_.set_counter(c_imu_, c.imu_samples);
  status_.set_counter(c_imu_fused_, c.imu_fused);
  status_.set_counter(c_gaps_, c.seq_gaps);
  status_.set_counter(c_nonfinite_, c.nonfinite);
  status_.set_counter(c_stale_, c.stale);
  status_.set_counter(c_malformed_, malformed_);
  status_.set_counter(c_unpaired_, c.imu_unpaired);
  status_.set_counter(c_fk_, c.fk_failures);
  status_.set_counter(c_rejected_, c.ekf_rejected);
  status_.set_counter(c_reinit_, c.reinit);
  status_.set_counter(c_refilter_, c.refilter_steps);
  status_.set_counter(c_published_, published_);
  status_.set_counter(c_input_stale_, input_stale_);
  status_.set_counter(c_imu_gaps_, c.imu_seq_gaps);
  status_.set_counter(c_imu_gap_events_, c.imu_gap_events);
  status_.set_counter(c_imu_gap_max_, c.imu_gap_max);
  const core::StreamGuard::Counters* g[] = {&joints_guard_.counters(), &imu_guard_.counters()};
  const std::array<int, 5>* slots[] = {&c_jg_, &c_ig_};
  for (int k = 0; k < 2; ++k) {
    const std::int64_t v[] = {g[k]->duplicates, g[k]->out_of_order, g[k]->implausible,
                              g[k]->restarts, g[k]->second_stream};
    for (int i = 0; i < 5; ++i) status_.set_counter((*slots[k])[i], v[i]);
  }
}

void EstimatorNode::set_state_rejections(std::int8_t state, const char* prefix, std::int64_t now) {
  const std::int64_t rej = rejected_total() + joints_guard_.counters().restarts + imu_guard_.counters().restarts;
  const std::int64_t period = static_cast<std::int64_t>(cfg_.status_period_ms * 1e3);
  // A restart is news at once; other rejections at most once per status period.
  const std::int64_t restarts = joints_guard_.counters().restarts + imu_guard_.counters().restarts;
  if (state == state_code_ && detail_ == nullptr && restarts == restarts_shown_ &&
      (rej == rej_shown_ || now - rej_shown_us_ < period))
    return;
  restarts_shown_ = restarts;
  rej_shown_ = rej;
  rej_shown_us_ = now;
  text_ = prefix;
  if (joints_guard_.rejected() + joints_guard_.counters().restarts > 0) {
    joints_guard_.describe(rej_buf_.data(), rej_buf_.size(), service::channel::kJoints);
    text_ += rej_buf_.data();
  }
  if (imu_guard_.rejected() + imu_guard_.counters().restarts > 0) {
    imu_guard_.describe(rej_buf_.data(), rej_buf_.size(), service::channel::kImu);
    if (text_.size() > std::char_traits<char>::length(prefix)) text_ += "; ";
    text_ += rej_buf_.data();
  }
  state_code_ = state;
  detail_ = nullptr;
  status_.set_state(state, text_);
}

void EstimatorNode::tick(std::int64_t now) {
  const bool second_stream =
      last_second_mono_us_ >= 0 &&
      static_cast<double>(now - last_second_mono_us_) <= cfg_.input_timeout_ms * 1e3;
  if (second_stream) {
    set_state_rejections(reflex::status_t::FAULT, "second stream on the input: ", now);
  } else if (last_joints_mono_us_ < 0) {
    set_state(reflex::status_t::STARTING, "waiting for joint samples");
  } else if (static_cast<double>(now - last_joints_mono_us_) > cfg_.input_timeout_ms * 1e3) {
    set_state(reflex::status_t::STALE, "no joint samples within service.input_timeout_ms");
  } else if (last_sample_stale_) {
    set_state(reflex::status_t::STALE, "IMU stale (pairing.imu_stale_ms) or input too old");
  } else if (est_.counters().nonfinite > nonfinite_seen_) {
    set_state(reflex::status_t::FAULT, "non-finite sensor sample rejected (IMU or joints)");
  } else if (last_sample_bad_) {
    set_state(reflex::status_t::FAULT, "last joint sample rejected or forward kinematics failed");
  } else if (rejected_total() + joints_guard_.counters().restarts + imu_guard_.counters().restarts > 0) {
    set_state_rejections(reflex::status_t::OK, "ok; rejected input: ", now);
  } else {
    set_state(reflex::status_t::OK, "ok");
  }
  update_counters();
  status_.maybe_publish(now, static_cast<std::int64_t>(cfg_.status_period_ms * 1e3));
  nonfinite_seen_ = est_.counters().nonfinite;
}

}  // namespace reflex::estimator
