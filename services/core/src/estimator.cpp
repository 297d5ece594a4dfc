// Platform state estimator: kinematics + EKF or UKF + numerical baseline, paired by utime. See
// estimator.h for the re-filtering design that handles the IMU transport delay.
#include "reflex/core/estimator.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace reflex::core {

Estimator::Estimator(const RobotConfig& robot, const EstimatorConfig& cfg)
    : cfg_(cfg),
      model_(robot),
      numeric_(cfg.numeric),
      f9_(cfg.ekf, robot.imu, robot.dynamics.gravity_mps2),
      f15_(cfg.ekf, robot.imu, robot.dynamics.gravity_mps2),
      hist_(std::clamp(cfg.history_samples, 2, kMaxHistory)),
      T_us_(std::max<std::int64_t>(1, std::llround(cfg.ekf.sample_time_s * 1e6))),
      x_seed_(robot.home_x) {}

void Estimator::reset() {
  head_ = 0;
  count_ = 0;
  dirty_age_ = -1;
  n_pending_ = 0;
  have_last_ = false;
  last_utime_ = last_seq_ = 0;
  newest_imu_utime_ = INT64_MIN;
  first_utime_ = INT64_MIN;
  newest_imu_seq_ = -1;
  max_imu_seq_in_ = -1;
  sticky_flags_ = 0;
  obs_counter_ = 0;
  obs_due_ = false;
  last_good_ = StateEstimate{};
  numeric_.reset();
  f9_.valid.fill(false);
  f15_.valid.fill(false);
}

void Estimator::attach(int age, const ImuSample& s) {
  Slot& sl = slots_[phys(age)];
  sl.meas.has_imu = true;
  sl.meas.f_S_mps2 = s.f_S_mps2;
  sl.meas.omega_S_radps = s.omega_S_radps;
  sl.imu_seq = s.seq;
  dirty_age_ = std::max(dirty_age_, age);
  if (s.utime_us > newest_imu_utime_) {
    newest_imu_utime_ = s.utime_us;
    newest_imu_seq_ = s.seq;
  }
  ++counters_.imu_fused;
}

Estimator::ImuResult Estimator::add_imu(const ImuSample& s) {
  if (!s.f_S_mps2.allFinite() || !s.omega_S_radps.allFinite()) {
    ++counters_.nonfinite;
    sticky_flags_ |= kFlagNonFinite;
    return ImuResult::kNonFinite;
  }
  ++counters_.imu_samples;
  if (max_imu_seq_in_ >= 0 && s.seq > max_imu_seq_in_ + 1) {
    const std::int64_t missing = s.seq - max_imu_seq_in_ - 1;
    counters_.imu_seq_gaps += missing;
    ++counters_.imu_gap_events;
    counters_.imu_gap_max = std::max(counters_.imu_gap_max, missing);
  }
  max_imu_seq_in_ = std::max(max_imu_seq_in_, s.seq);
  const double tol = cfg_.imu_pair_tolerance_us;
  if (count_ == 0 || s.utime_us > slots_[head_].utime_us + tol) {
    // Ahead of the joints (the usual case without delay): wait for its joint sample.
    if (n_pending_ == kMaxPending) {
      std::move(pending_.begin() + 1, pending_.end(), pending_.begin());
      --n_pending_;
      ++counters_.imu_unpaired;
    }
    pending_[n_pending_++] = s;
    return ImuResult::kPending;
  }
  for (int age = 0; age < count_; ++age) {
    const Slot& sl = slots_[phys(age)];
    if (std::abs(static_cast<double>(sl.utime_us - s.utime_us)) <= tol) {
      if (sl.meas.has_imu) return ImuResult::kDuplicate;
      // The oldest slot's prior is gone, so it can only take an IMU sample if it starts the filter.
      if (age == count_ - 1 && !sl.reinit) {
        ++counters_.stale;
        return ImuResult::kTooLate;
      }
      attach(age, s);
      return ImuResult::kAttached;
    }
    if (sl.utime_us < s.utime_us) break;  // slots are ordered; it falls into a gap
  }
  if (s.utime_us < slots_[phys(count_ - 1)].utime_us) {
    ++counters_.stale;
    return ImuResult::kTooLate;
  }
  ++counters_.imu_unpaired;
  return ImuResult::kUnpaired;
}

template <int NX>
void Estimator::refilter(Filter<NX>& f, int from_age) {
  counters_.refilter_steps += from_age;  // steps beyond the on-time one
  for (int age = from_age; age >= 0; --age) {
    const int p = phys(age);
    const Slot& sl = slots_[p];
    auto& st = f.post[p];
    const bool prior_ok = !sl.reinit && age + 1 < count_ && f.valid[phys(age + 1)];
    if (prior_ok) {
      st = f.post[phys(age + 1)];
      f.model().predict(st, sl.n_steps);
    } else if (sl.meas.has_pose) {
      // Start (or restart) from the kinematics of this slot.
      f.model().init(sl.meas.x_E, sl.xd_E, st);
      if (age == 0) ++counters_.reinit;
    } else {
      f.valid[p] = false;
      continue;
    }
    f.valid[p] = true;
    if ((sl.meas.has_pose || sl.meas.has_imu) && !f.update(st, sl.meas))
      ++counters_.ekf_rejected;
  }
}

template <int NX>
void Estimator::observability(const Filter<NX>& f) {
  const int p = phys(0);
  if (count_ > 0 && f.valid[p]) last_obs_sv_ = f.model().observability(f.post[p].x, last_observable_);
}

void Estimator::evaluate_observability() {
  if (!obs_due_) return;
  obs_due_ = false;
  if (cfg_.ekf.bias_states)
    observability(f15_);
  else
    observability(f9_);
}

template <int NX>
void Estimator::fill_filter_output(Filter<NX>& f, StateEstimate& out) {
  const int p = phys(0);
  out.n_states = NX;
  out.filter_kind = cfg_.ekf.kind;
  out.filter_valid = f.valid[p];
  if (!f.valid[p]) return;
  const auto& st = f.post[p];
  out.xdd_ekf = st.x.template segment<3>(ekf_index::kAcc);
  for (int i = 0; i < NX; ++i) out.p_diag[i] = st.P(i, i);
  if constexpr (NX == 15) {
    out.bias.template head<3>() = st.x.template segment<3>(ekf_index::kBiasAcc);
    out.bias.template tail<3>() = st.x.template segment<3>(ekf_index::kBiasGyro);
  }
  out.observable = last_observable_;
  out.obs_min_sv = last_obs_sv_;
}

bool Estimator::process_joints(const JointSample& s, StateEstimate& out) {
  evaluate_observability();  // the previous sample's, if the caller did not run it
  const int flags_in = sticky_flags_;
  sticky_flags_ = 0;
  auto reject = [&](int flag) {
    out = last_good_;
    out.utime_us = s.utime_us;
    out.answers_seq = s.seq;
    out.tau_m_Nm = s.tau_m_Nm.allFinite() ? s.tau_m_Nm : last_good_.tau_m_Nm;
    out.flags = flags_in | flag;
    out.imu_fresh = false;
    return false;
  };
  if (!s.q_a_rad.allFinite() || !s.qd_a_radps.allFinite() || !s.tau_m_Nm.allFinite()) {
    ++counters_.nonfinite;
    // Not a seq gap later on; the filter still predicts over its time (last_utime_ unchanged).
    if (!have_last_ || s.seq > last_seq_) last_seq_ = s.seq;
    return reject(kFlagNonFinite);
  }
  if (have_last_ && s.utime_us <= last_utime_) {
    ++counters_.stale;  // duplicate or out of order: never rewinds the filter
    return reject(kFlagStale);
  }
  ++counters_.samples;
  int flags = flags_in;
  int n_steps = 1;
  bool reinit = !have_last_;
  if (have_last_) {
    if (s.seq != last_seq_ + 1) {
      flags |= kFlagSeqGap;
      if (s.seq > last_seq_ + 1) counters_.seq_gaps += s.seq - last_seq_ - 1;
    }
    n_steps = static_cast<int>(
        std::max<std::int64_t>(1, (s.utime_us - last_utime_ + T_us_ / 2) / T_us_));
    if (n_steps > cfg_.max_gap_samples) reinit = true;
  }
  have_last_ = true;
  last_utime_ = s.utime_us;
  last_seq_ = s.seq;

  // Pose and velocity from the kinematics (paper III-A), FK seeded with the previous solution.
  Vec3 x = x_seed_;
  const FkStatus fk = model_.forward_kinematics(s.q_a_rad, x, cfg_.fk);
  bool pose_ok = (fk == FkStatus::kConverged) && x.allFinite();
  Vec3 xd = Vec3::Zero();
  if (pose_ok) {
    // J_qa_x maps xd -> qd_a, so xd = J_qa_x^-1 qd_a: solve with its LU, never invert.
    pose_ok = model_.kinematics(x, ws_.xd, ws_);
    if (pose_ok) {
      xd = ws_.lu_J_qa_x.solve(s.qd_a_radps);
      pose_ok = xd.allFinite();
    }
  }
  if (pose_ok) {
    x_seed_ = x;
    ws_.xd = xd;  // also the velocity a (re-)initialisation starts from
  } else {
    ++counters_.fk_failures;
  }

  // New slot, paired with any IMU sample that arrived before it.
  head_ = (head_ + 1) % hist_;
  count_ = std::min(count_ + 1, hist_);
  if (dirty_age_ >= 0) dirty_age_ = std::min(dirty_age_ + 1, count_ - 1);
  Slot& sl = slots_[head_];
  sl = Slot{};
  sl.utime_us = s.utime_us;
  sl.n_steps = n_steps;
  sl.reinit = reinit;
  sl.meas.has_pose = pose_ok;
  sl.meas.x_E = x;
  sl.xd_E = xd;
  int keep = 0;
  for (int i = 0; i < n_pending_; ++i) {
    const ImuSample& im = pending_[i];
    const double dt = static_cast<double>(im.utime_us - s.utime_us);
    if (std::abs(dt) <= cfg_.imu_pair_tolerance_us && !sl.meas.has_imu) {
      attach(0, im);
    } else if (dt > cfg_.imu_pair_tolerance_us) {
      pending_[keep++] = im;  // still ahead
    } else {
      ++counters_.imu_unpaired;  // its joint sample never came
    }
  }
  n_pending_ = keep;
  dirty_age_ = std::max(dirty_age_, 0);

  obs_due_ = (obs_counter_++ % std::max(1, cfg_.ekf.observability_period)) == 0;
  out = StateEstimate{};
  if (cfg_.ekf.bias_states) {
    refilter(f15_, dirty_age_);
    fill_filter_output(f15_, out);
  } else {
    refilter(f9_, dirty_age_);
    fill_filter_output(f9_, out);
  }
  dirty_age_ = -1;

  out.utime_us = s.utime_us;
  out.answers_seq = s.seq;
  out.imu_seq = newest_imu_seq_;
  out.x_E = pose_ok ? x : last_good_.x_E;
  out.xd_E = pose_ok ? xd : last_good_.xd_E;
  out.xdd_numeric = pose_ok ? numeric_.step(x, s.utime_us) : last_good_.xdd_numeric;
  out.tau_m_Nm = s.tau_m_Nm;
  out.fk_status = static_cast<int>(fk);
  const double age_us = static_cast<double>(s.utime_us - newest_imu_utime_);
  out.imu_fresh = newest_imu_seq_ >= 0 &&
                  age_us <= cfg_.imu_delay_ms * 1e3 + cfg_.imu_pair_tolerance_us;
  // Stale: the newest fused IMU sample (or, before the first, the first joint sample: a grace
  // period for a delayed IMU stream to start) is older than imu_stale_ms.
  if (first_utime_ == INT64_MIN) first_utime_ = s.utime_us;
  const std::int64_t ref_us = newest_imu_seq_ >= 0 ? newest_imu_utime_ : first_utime_;
  if (static_cast<double>(s.utime_us - ref_us) > cfg_.imu_stale_ms * 1e3) flags |= kFlagStale;
  out.flags = flags;
  last_good_ = out;
  return true;
}

}  // namespace reflex::core
