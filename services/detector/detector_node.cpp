#include "detector_node.h"

#include <cmath>
#include <cstring>

#include "reflex/core/estimator.h"

namespace reflex::detector {

DetectorNode::DetectorNode(lcm::LCM& lcm, const core::Model& model,
                           const core::DetectorConfig& cfg)
    : lcm_(lcm), det_(model, cfg), status_(lcm, "detector"), guard_(cfg.window) {
  c_samples = status_.add_counter("samples");
  c_malformed = status_.add_counter("malformed");
  c_nonfinite = status_.add_counter("nonfinite_input");
  c_kinematics = status_.add_counter("kinematics_fail");
  c_out_of_order = status_.add_counter("out_of_order");
  c_seq_gaps = status_.add_counter("seq_gaps");
  c_events = status_.add_counter("contact_events");
  c_upstream_flags = status_.add_counter("state_flags");
  c_encode_fail = status_.add_counter("encode_fail");
  c_duplicates = status_.add_counter("duplicates");
  c_implausible = status_.add_counter("implausible");
  c_restarts = status_.add_counter("restarts");
  c_second_stream = status_.add_counter("second_stream");
  c_rejected_input = status_.add_counter("rejected_input");
  c_not_evaluated = status_.add_counter("not_evaluated");
  c_upstream_stops = status_.add_counter("upstream_stops");
  c_stops_at_rest = status_.add_counter("upstream_stops_at_rest");
  stop_detail_.reserve(512);

  const int n = det_.num_methods();
  wrench_msg_.n_methods = static_cast<std::int16_t>(n);
  wrench_msg_.methods.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    auto& e = wrench_msg_.methods[static_cast<std::size_t>(i)];
    e.method = det_.method_name(i);
    for (int a = 0; a < 3; ++a) {
      e.wrench[a] = 0.0;
      e.threshold[a] = 0.0;
      e.exceeded[a] = false;
    }
  }
  wrench_msg_.utime = wrench_msg_.seq = wrench_msg_.answers_seq = wrench_msg_.publish_mono_us = 0;
  wrench_msg_.primary = static_cast<std::int16_t>(det_.primary_index());
  wrench_msg_.state_flags = 0;
  buf_.resize(static_cast<std::size_t>(wrench_msg_.getEncodedSize()) + 64);
  status_.set_state(reflex::status_t::STARTING, "waiting for REFLEX_STATE");
  service::subscribe(lcm_, service::channel::kState, &DetectorNode::on_state, this)
      ->setQueueCapacity(service::kSampleQueueCapacity);
  service::subscribe(lcm_, service::channel::kStatus, &DetectorNode::on_status, this)
      ->setQueueCapacity(service::kSampleQueueCapacity);
}

void DetectorNode::on_state(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  reflex::state_t s;
  if (!service::decode(rbuf, s)) {
    status_.inc(c_malformed);
    return;
  }
  process(s);
}

void DetectorNode::on_status(const lcm::ReceiveBuffer* rbuf, const std::string&) {
  reflex::status_t st;
  if (!service::decode(rbuf, st) || !service::status_is_from(st.service)) {
    status_.inc(c_malformed);
    return;
  }
  if (st.service == "bridge") {
    const std::int8_t before = bridge_state_;
    bridge_state_ = st.state;
    const bool was_stopped = before == reflex::status_t::STOPPED || before == reflex::status_t::FAULT;
    if (st.state == reflex::status_t::FAULT && before != reflex::status_t::FAULT) {
      start_upstream_stop("bridge", st.detail);
    } else if (st.state == reflex::status_t::STOPPED && !was_stopped && !primary_in_episode_) {
      start_upstream_stop("bridge", st.detail);
    } else if (st.state == reflex::status_t::OK && stop_until_us_ != INT64_MIN) {
      stop_pending_ = false;  // resumed: contact is evaluated again
      stop_until_us_ = INT64_MIN;
      update_state();
    }
    return;
  }
  if (st.service == "safety") {
    const std::int8_t before = safety_state_;
    safety_state_ = st.state;
    if (st.state == reflex::status_t::FAULT && before != reflex::status_t::FAULT)
      start_upstream_stop("safety", st.detail);
    return;
  }
  if (st.service != "estimator") return;
  if (st.state != estimator_state_ || st.detail != estimator_detail_) {
    estimator_state_ = st.state;
    estimator_detail_ = st.detail;
    update_state();
  }
}

void DetectorNode::start_upstream_stop(const std::string& service, const std::string& detail) {
  // The window masks the transient of a robot braking on a stop the detector did not cause. A
  // robot at rest has none: the start-up hold (the safety answers STOP until its first wrench; a
  // late first wrench on a loaded machine) must not turn into NaN wrenches, which the arming
  // safety takes for a fault (seen in CI: a latched "non-finite wrench at seq 1" before any
  // motion). Before the first state the robot has not been seen moving either.
  const double v = std::hypot(in_.xd_E[0], in_.xd_E[1]);
  if (!have_state_ || (v < kRestSpeed_mps && std::abs(in_.xd_E[2]) < kRestRate_radps)) {
    status_.inc(c_stops_at_rest);
    return;
  }
  status_.inc(c_upstream_stops);
  stop_pending_ = true;
  stop_detail_ = service;
  stop_detail_ += " ";
  stop_detail_ += detail;
  update_state();
}

void DetectorNode::update_state() {
  if (estimator_state_ == reflex::status_t::STALE || estimator_state_ == reflex::status_t::FAULT) {
    status_.set_state(reflex::status_t::STALE,
                      std::string("upstream estimator ") +
                          (estimator_state_ == reflex::status_t::STALE ? "STALE" : "FAULT") +
                          ": " + estimator_detail_);
  } else if (second_stream_) {
    guard_.describe(rej_buf_.data(), rej_buf_.size(), service::channel::kState);
    status_.set_state(reflex::status_t::FAULT, std::string("second stream on the input: ") + rej_buf_.data());
  } else if (!have_state_) {
    status_.set_state(reflex::status_t::STARTING, "waiting for REFLEX_STATE");
  } else if (last_status_ == core::DetectorStatus::kNonFinite) {
    status_.set_state(reflex::status_t::FAULT,
                      "non-finite state at seq " + std::to_string(last_bad_seq_));
  } else if (last_status_ == core::DetectorStatus::kKinematics) {
    status_.set_state(reflex::status_t::FAULT,
                      "pose not reachable at seq " + std::to_string(last_bad_seq_));
  } else if (last_status_ == core::DetectorStatus::kNotEvaluated && last_rejected_input_) {
    status_.set_state(reflex::status_t::FAULT,
                      "the estimator rejected the sensor sample of joints seq " +
                          std::to_string(last_bad_seq_) + " (state flags): not evaluated");
  } else if (stop_pending_ || stop_until_us_ != INT64_MIN) {
    status_.set_state(reflex::status_t::OK,
                      "contact not evaluated for " + std::to_string(det_.config().upstream_stop_window_s) +
                          " s after a stop it did not cause: " + stop_detail_);
  } else if (guard_.rejected() + guard_.counters().restarts > 0) {
    guard_.describe(rej_buf_.data(), rej_buf_.size(), service::channel::kState);
    status_.set_state(reflex::status_t::OK, std::string("ok; rejected input: ") + rej_buf_.data());
  } else {
    status_.set_state(reflex::status_t::OK, "");
  }
}

void DetectorNode::process(const reflex::state_t& s) {
  const std::int64_t t0 = service::mono_us();
  const core::StreamVerdict v = guard_.check(s.seq, s.utime);
  const auto& g = guard_.counters();
  status_.set_counter(c_duplicates, g.duplicates);
  status_.set_counter(c_implausible, g.implausible);
  status_.set_counter(c_restarts, g.restarts);
  status_.set_counter(c_second_stream, g.second_stream);
  if (g.second_stream > second_seen_) {
    second_seen_ = g.second_stream;
    since_second_ = 0;
    if (!second_stream_) {
      second_stream_ = true;
      update_state();
    }
  } else if (second_stream_ && core::StreamGuard::passes(v) && ++since_second_ > kSecondClearStates) {
    second_stream_ = false;  // gone for a second of samples
    update_state();
  }
  if (!core::StreamGuard::passes(v)) {
    // Duplicates count as out of order too (not ahead of the stream).
    if (v == core::StreamVerdict::kDuplicate || v == core::StreamVerdict::kOutOfOrder)
      status_.inc(c_out_of_order);
    return;  // tick() names it in the detail
  }
  if (v == core::StreamVerdict::kRestart) {
    det_.reset();  // the estimator's stream started anew
    have_state_ = false;
  }
  if (have_state_ && s.seq != last_state_seq_ + 1) status_.inc(c_seq_gaps);
  if (s.flags != 0) status_.inc(c_upstream_flags);
  for (int a = 0; a < 3; ++a) {
    in_.x_E[a] = s.x_E[a];
    in_.xd_E[a] = s.xd_E[a];
    in_.xdd_ekf[a] = s.xdd_ekf[a];
    in_.xdd_numeric[a] = s.xdd_numeric[a];
    in_.tau_m_Nm[a] = s.tau_m_Nm[a];
  }
  in_.utime_us = s.utime;
  in_.tag = s.answers_seq;
  if (stop_pending_) {
    stop_pending_ = false;
    stop_until_us_ =
        s.utime + static_cast<std::int64_t>(std::llround(det_.config().upstream_stop_window_s * 1e6));
  }
  const bool rejected_input = (s.flags & core::kFlagNonFinite) != 0;
  const bool stopping = stop_until_us_ != INT64_MIN && s.utime < stop_until_us_;
  if (stop_until_us_ != INT64_MIN && !stopping) {
    stop_until_us_ = INT64_MIN;  // the window is over
    update_state();
  }
  in_.evaluate = !rejected_input && !stopping;
  const core::DetectorStatus st = det_.step(in_, out_);
  if (st == core::DetectorStatus::kTimeOrder) {
    status_.inc(c_out_of_order);
    return;
  }
  have_state_ = true;
  last_state_seq_ = s.seq;
  status_.inc(c_samples);
  status_.set_utime(s.utime);
  if (st == core::DetectorStatus::kNonFinite) status_.inc(c_nonfinite);
  if (st == core::DetectorStatus::kKinematics) status_.inc(c_kinematics);
  if (st == core::DetectorStatus::kNotEvaluated) status_.inc(c_not_evaluated);
  if (rejected_input) status_.inc(c_rejected_input);
  if (st != core::DetectorStatus::kOk) last_bad_seq_ = s.answers_seq;
  const bool changed = st != last_status_ || status_.state() == reflex::status_t::STARTING ||
                       (st == core::DetectorStatus::kNotEvaluated && rejected_input != last_rejected_input_);
  last_status_ = st;
  if (st == core::DetectorStatus::kNotEvaluated) last_rejected_input_ = rejected_input;
  if (changed) update_state();
  primary_in_episode_ = out_.m[det_.primary_index()].in_episode;

  // Completed events first (the safety service reacts on the wrench's exceeded flags of the
  // detection sample itself; the event refines the class / isolation, see detector.h).
  if (out_.n_events > 0)
    for (int i = 0; i < out_.n_methods; ++i)
      if (out_.m[i].event) publish_event(s, i);
  publish_wrench(s);
  status_.cycle_time(static_cast<double>(service::mono_us() - t0));
}

void DetectorNode::publish_wrench(const reflex::state_t& s) {
  reflex::wrench_t& w = wrench_msg_;
  w.utime = s.utime;
  w.seq = wrench_seq_++;
  w.answers_seq = s.answers_seq;
  w.state_flags = s.flags;  // the safety's sensor-fault stop reads it here (no REFLEX_STATE there)
  for (int i = 0; i < out_.n_methods; ++i) {
    auto& e = w.methods[static_cast<std::size_t>(i)];
    const core::MethodOutput& m = out_.m[i];
    for (int a = 0; a < 3; ++a) {
      e.wrench[a] = m.wrench[a];
      e.threshold[a] = m.threshold[a];
      e.exceeded[a] = m.exceeded[a];
    }
  }
  w.publish_mono_us = service::mono_us();
  if (!service::publish_encoded(lcm_, service::channel::kWrench, w, buf_)) status_.inc(c_encode_fail);
}

void DetectorNode::publish_event(const reflex::state_t& s, int i) {
  status_.inc(c_events);
  const core::MethodOutput& m = out_.m[i];
  reflex::contact_t c;
  c.utime = m.event_utime_us;  // the detection sample k, not the sample completing the event
  c.seq = contact_seq_++;
  c.answers_seq = m.event_tag;
  c.method = det_.method_name(i);
  c.primary = i == det_.primary_index();
  c.axis = static_cast<std::int8_t>(m.event_axis);
  for (int a = 0; a < 3; ++a) {
    c.wrench[a] = m.event_wrench[a];
    c.threshold[a] = m.threshold[a];
    c.xd_E[a] = m.event_xd_E[a];
  }
  c.body = core::body_name(m.isolation);
  c.body_confidence = m.isolation.confidence;
  c.contact_class = core::class_name(m.classification.cls);
  c.class_confidence = m.classification.confidence;
  c.publish_mono_us = service::mono_us();
  (void)s;
  if (!service::publish_encoded(lcm_, service::channel::kContact, c, buf_)) status_.inc(c_encode_fail);
}

void DetectorNode::tick(std::int64_t now_mono_us) {
  // Rejected input goes into the detail at most every 100 ms (a flood of junk must not become a
  // flood of status messages).
  const std::int64_t rej = guard_.rejected() + guard_.counters().restarts;
  if (rej != rej_shown_ && now_mono_us - rej_shown_us_ >= 100000) {
    rej_shown_ = rej;
    rej_shown_us_ = now_mono_us;
    update_state();
  }
  status_.maybe_publish(now_mono_us);
}

}  // namespace reflex::detector
