// Estimator (kinematics + EKF or UKF + baseline) behaviour: non-finite input, seq gaps,
// staleness, utime pairing, IMU delay by re-filtering, determinism, bias states.
#include <cstring>

#include <catch2/catch.hpp>

#include "estimator_synth.h"

using namespace reflex::core;

namespace {

// Drives an estimator with synthetic samples one at a time.
struct Feed {
  RobotConfig robot = RobotConfig::imes_bench();
  synth::Rectangle traj;
  synth::SensorSpec spec;
  std::mt19937_64 rng{7};
  std::normal_distribution<double> n01{0.0, 1.0};
  Vec3 q_prev = Vec3::Zero();

  JointSample joints(const Estimator& est, int k) {
    const auto ts = traj.at(k * 1e-3);
    Vec9 q;
    est.model().inverse_kinematics(ts.x, q);
    JointSample js;
    js.utime_us = k * 1000;
    js.seq = k;
    for (int i = 0; i < 3; ++i) js.q_a_rad[i] = q[3 * i] + spec.enc_sigma_rad * n01(rng);
    js.qd_a_radps = (js.q_a_rad - q_prev) / 1e-3;
    q_prev = js.q_a_rad;
    js.tau_m_Nm = Vec3(0.1 * k, 0.2, 0.3);
    return js;
  }
  ImuSample imu(int k) {
    const auto ts = traj.at(k * 1e-3);
    ImuSample s;
    s.utime_us = k * 1000;
    s.seq = k;
    imu_output<double>(ts.x, ts.xd, ts.xdd, robot.imu.position_m,
                       robot.imu.euler_xyz_deg * synth::kDeg, robot.dynamics.gravity_mps2,
                       s.omega_S_radps, s.f_S_mps2);
    for (int i = 0; i < 3; ++i) s.f_S_mps2[i] += spec.acc_sigma_mps2 * n01(rng);
    return s;
  }
};

bool same(const StateEstimate& a, const StateEstimate& b) {
  return a.utime_us == b.utime_us && a.answers_seq == b.answers_seq && a.imu_seq == b.imu_seq &&
         a.x_E == b.x_E && a.xd_E == b.xd_E && a.xdd_ekf == b.xdd_ekf &&
         a.xdd_numeric == b.xdd_numeric && a.p_diag == b.p_diag && a.flags == b.flags &&
         a.observable == b.observable && a.obs_min_sv == b.obs_min_sv && a.bias == b.bias &&
         a.filter_kind == b.filter_kind && a.n_states == b.n_states;
}

}  // namespace

TEST_CASE("kinematics give pose and velocity; tau passed through; answers_seq") {
  Feed f;
  Estimator est(f.robot, {});
  StateEstimate out;
  for (int k = 0; k < 600; ++k) {
    est.add_imu(f.imu(k));
    REQUIRE(est.process_joints(f.joints(est, k), out));
  }
  const auto ts = f.traj.at(599e-3);
  CHECK((out.x_E - ts.x).norm() < 2e-5);
  CHECK((out.xd_E - ts.xd).norm() < 0.05);  // encoder differences: noisy and half a sample late
  CHECK(out.answers_seq == 599);
  CHECK(out.utime_us == 599000);
  CHECK(out.imu_seq == 599);
  CHECK(out.tau_m_Nm.isApprox(Vec3(59.9, 0.2, 0.3)));
  CHECK(out.imu_fresh);
  CHECK(out.flags == 0);
  CHECK(out.n_states == 9);
  CHECK(out.filter_kind == FilterKind::kEkf);  // the default
  CHECK(out.fk_status == 0);
  CHECK(out.observable);
  CHECK((out.xdd_ekf - ts.xdd).head<2>().norm() < 0.5);
  CHECK(est.counters().samples == 600);
  CHECK(est.counters().imu_fused == 600);
}

TEST_CASE("non-finite input is rejected, counted, flagged, and the last good state kept") {
  Feed f;
  Estimator est(f.robot, {});
  StateEstimate out, good;
  for (int k = 0; k < 300; ++k) {
    est.add_imu(f.imu(k));
    est.process_joints(f.joints(est, k), good);
  }
  JointSample bad = f.joints(est, 300);
  bad.q_a_rad[1] = std::nan("");
  est.add_imu(f.imu(300));
  CHECK_FALSE(est.process_joints(bad, out));
  CHECK(est.counters().nonfinite == 1);
  CHECK((out.flags & kFlagNonFinite) != 0);
  CHECK(out.x_E == good.x_E);
  CHECK(out.xdd_ekf == good.xdd_ekf);
  CHECK(out.answers_seq == 300);
  // A non-finite IMU sample: not fused, flagged on the next estimate.
  ImuSample bi = f.imu(301);
  bi.omega_S_radps[2] = INFINITY;
  CHECK(est.add_imu(bi) == Estimator::ImuResult::kNonFinite);
  CHECK(est.process_joints(f.joints(est, 301), out));
  CHECK(est.counters().nonfinite == 2);
  CHECK((out.flags & kFlagNonFinite) != 0);
  CHECK(out.xdd_ekf.allFinite());
  CHECK(out.imu_seq == 299);  // the IMU sample of the rejected joint sample was not paired
  CHECK((out.flags & kFlagSeqGap) == 0);  // a rejected sample is not a gap
  // Clean again.
  est.add_imu(f.imu(302));
  CHECK(est.process_joints(f.joints(est, 302), out));
  CHECK(out.flags == kFlagSeqGap * 0);
  CHECK(out.imu_seq == 302);
}

TEST_CASE("seq gaps are counted and the filter predicts through them") {
  Feed f, g;
  Estimator est(f.robot, {}), ref(g.robot, {});
  StateEstimate out, rout;
  for (int k = 0; k < 800; ++k) {
    const JointSample js = f.joints(est, k);
    const ImuSample im = f.imu(k);
    ref.add_imu(im);
    ref.process_joints(js, rout);
    if (k >= 500 && k < 505) continue;  // five samples lost
    est.add_imu(im);
    est.process_joints(js, out);
    if (k == 505) {
      CHECK((out.flags & kFlagSeqGap) != 0);
      CHECK(est.counters().seq_gaps == 5);
      // Predicted through: the pose from FK is exact, the acceleration close to the gap-free run.
      CHECK((out.xdd_ekf - rout.xdd_ekf).head<2>().norm() < 0.5);
    }
    if (k == 506) CHECK((out.flags & kFlagSeqGap) == 0);
  }
  CHECK(est.counters().reinit == 1);
  CHECK((out.xdd_ekf - rout.xdd_ekf).norm() < 1e-3);
}

TEST_CASE("IMU bursts: predicted through on the kinematics, counted; longer than imu_stale_ms: stale") {
  Feed f, g;
  Estimator est(f.robot, {}), ref(g.robot, {});
  StateEstimate out, rout;
  bool stale_in_short = false, stale_in_long = false;
  for (int k = 0; k < 900; ++k) {
    const JointSample js = f.joints(est, k);
    const ImuSample im = f.imu(k);
    ref.add_imu(im);
    ref.process_joints(js, rout);
    const bool short_burst = k >= 400 && k < 405;  // 5 ms < imu_stale_ms (20 ms)
    const bool long_burst = k >= 600 && k < 630;   // 30 ms > imu_stale_ms
    if (!short_burst && !long_burst) est.add_imu(im);
    REQUIRE(est.process_joints(js, out));
    REQUIRE(out.filter_valid);
    REQUIRE(out.xdd_ekf.allFinite());
    if (short_burst) {
      stale_in_short |= (out.flags & kFlagStale) != 0;
      CHECK_FALSE(out.imu_fresh);
      CHECK(out.imu_seq == 399);
      // Predicted through on the kinematics alone: still near the uninterrupted run.
      CHECK((out.xdd_ekf - rout.xdd_ekf).head<2>().norm() < 2.0);
    }
    if (long_burst) stale_in_long |= (out.flags & kFlagStale) != 0;
    if (k == 405) {
      CHECK(est.counters().imu_seq_gaps == 5);
      CHECK(est.counters().imu_gap_events == 1);
      CHECK(out.imu_fresh);
    }
    if (k == 629) CHECK((out.flags & kFlagStale) != 0);  // 30 ms after the last IMU: > 20 ms
    if (k == 631) CHECK((out.flags & kFlagStale) == 0);  // back once the IMU returns
  }
  CHECK_FALSE(stale_in_short);
  CHECK(stale_in_long);
  CHECK(est.counters().imu_seq_gaps == 35);
  CHECK(est.counters().imu_gap_events == 2);
  CHECK(est.counters().imu_gap_max == 30);
  CHECK(est.counters().seq_gaps == 0);      // joint stream complete
  CHECK(est.counters().reinit == 1);        // never re-initialised
  CHECK((out.xdd_ekf - rout.xdd_ekf).norm() < 1e-2);  // converged back onto the gap-free run
}

TEST_CASE("stale: no IMU for longer than imu_stale_ms, and out-of-order joint samples") {
  Feed f;
  EstimatorConfig cfg;
  cfg.imu_stale_ms = 10.0;
  Estimator est(f.robot, cfg);
  StateEstimate out;
  est.process_joints(f.joints(est, 0), out);
  CHECK((out.flags & kFlagStale) == 0);  // no IMU yet: start-up grace of imu_stale_ms
  CHECK_FALSE(out.imu_fresh);
  for (int k = 1; k < 12; ++k) est.process_joints(f.joints(est, k), out);
  CHECK((out.flags & kFlagStale) != 0);  // 11 ms without any IMU
  for (int k = 12; k < 100; ++k) {
    est.add_imu(f.imu(k));
    est.process_joints(f.joints(est, k), out);
  }
  CHECK(out.flags == 0);
  for (int k = 100; k < 120; ++k) {  // IMU stops
    est.process_joints(f.joints(est, k), out);
    const bool expect_stale = (k - 99) > 10;
    CHECK(((out.flags & kFlagStale) != 0) == expect_stale);
    CHECK_FALSE(out.imu_fresh);
  }
  // A joint sample older than the newest one is refused and flagged.
  JointSample old = f.joints(est, 50);
  CHECK_FALSE(est.process_joints(old, out));
  CHECK((out.flags & kFlagStale) != 0);
  CHECK(est.counters().stale == 1);
}

TEST_CASE("pairing by utime, not arrival: an IMU sample after its joint sample is fused late") {
  Feed f;
  EstimatorConfig cfg;
  cfg.imu_pair_tolerance_us = 200;
  Estimator est(f.robot, cfg);
  StateEstimate out;
  for (int k = 0; k < 200; ++k) {
    est.process_joints(f.joints(est, k), out);  // IMU of sample k arrives after its joints
    CHECK(est.add_imu(f.imu(k)) == Estimator::ImuResult::kAttached);
  }
  CHECK(est.counters().imu_fused == 200);
  CHECK(est.counters().refilter_steps == 199);
  CHECK(out.imu_seq == 198);  // sample 199's IMU is fused when the next joint sample comes
  // An IMU sample at a time with no joint sample is not paired.
  ImuSample odd = f.imu(195);
  odd.utime_us = 195500;
  CHECK(est.add_imu(odd) == Estimator::ImuResult::kUnpaired);
  CHECK(est.add_imu(f.imu(195)) == Estimator::ImuResult::kDuplicate);
  // Too late for the re-filter window.
  CHECK(est.add_imu(f.imu(10)) == Estimator::ImuResult::kTooLate);
}

namespace {

// The delay tests' feed: n samples from `f`; `in_time` (and `also`, if given) gets each IMU sample
// with its joint sample, `late` gets it d samples late and the last d + 1 together before the final
// joint sample. Checks the late estimator's imu_seq per sample; returns how many of its estimates
// (k in (10, n - 1)) were IMU-fresh.
int feed_late_imu(Feed& f, int n, int d, Estimator& in_time, StateEstimate& o_in_time, Estimator& late,
                  StateEstimate& o_late, Estimator* also = nullptr, StateEstimate* o_also = nullptr) {
  std::vector<JointSample> js;
  std::vector<ImuSample> im;
  for (int k = 0; k < n; ++k) {
    js.push_back(f.joints(in_time, k));
    im.push_back(f.imu(k));
  }
  int fresh = 0;
  for (int k = 0; k < n; ++k) {
    in_time.add_imu(im[k]);
    in_time.process_joints(js[k], o_in_time);
    if (also) {
      also->add_imu(im[k]);
      also->process_joints(js[k], *o_also);
    }
    if (k == n - 1) {
      for (int j = k - d; j <= k; ++j) late.add_imu(im[j]);
    } else if (k >= d) {
      late.add_imu(im[k - d]);
    }
    late.process_joints(js[k], o_late);
    if (k > 10 && k < n - 1) {
      CHECK(o_late.imu_seq == k - d);
      fresh += o_late.imu_fresh;
    }
  }
  return fresh;
}

}  // namespace

TEST_CASE("IMU delay: re-filtering gives the in-order posterior once the IMU has arrived") {
  // Run A: IMU in time. Run B: IMU 3 samples late, then the last three delivered at once before
  // the final joint sample. The final estimates must agree to rounding.
  Feed fa, fb;
  EstimatorConfig cfg;
  cfg.imu_delay_ms = 3;
  Estimator a(fa.robot, {}), b(fb.robot, cfg);
  StateEstimate oa, ob;
  const int n = 700, d = 3;
  const int fresh = feed_late_imu(fa, n, d, a, oa, b, ob);
  CHECK(fresh == n - 12);  // within the configured delay: fresh
  CHECK((oa.xdd_ekf - ob.xdd_ekf).norm() < 1e-9);
  CHECK(oa.p_diag == ob.p_diag);
  CHECK(b.counters().refilter_steps >= d * (n - 2 * d));
}

TEST_CASE("UKF: IMU delay of 3-4 samples, re-filtering gives the in-order posterior") {
  // As the EKF's test above, with ekf.kind = ukf, both state dimensions, delays 3 and 4.
  for (bool bias : {false, true}) {
    for (int d : {3, 4}) {
      Feed fa, fb;
      EstimatorConfig ca, cb;
      ca.ekf.kind = cb.ekf.kind = FilterKind::kUkf;
      ca.ekf.bias_states = cb.ekf.bias_states = bias;
      cb.imu_delay_ms = d;
      EstimatorConfig ce = ca;
      ce.ekf.kind = FilterKind::kEkf;
      Estimator a(fa.robot, ca), b(fb.robot, cb), e(fa.robot, ce);
      StateEstimate oa, ob, oe;
      const int n = 700;
      const int fresh = feed_late_imu(fa, n, d, a, oa, b, ob, &e, &oe);
      INFO("bias states " << bias << " delay " << d);
      // It is the UKF that runs: the EKF on the same data ends elsewhere (paper Q, see e2e).
      CHECK((oe.xdd_ekf - oa.xdd_ekf).norm() > 1e-3);
      CHECK(fresh == n - 12);
      CHECK(oa.filter_kind == FilterKind::kUkf);
      CHECK(ob.filter_kind == FilterKind::kUkf);
      CHECK(ob.n_states == (bias ? 15 : 9));
      CHECK((oa.xdd_ekf - ob.xdd_ekf).norm() < 1e-9);
      CHECK((oa.bias - ob.bias).norm() < 1e-9);
      CHECK(oa.p_diag == ob.p_diag);
      CHECK(b.counters().refilter_steps >= d * (n - 2 * d));
      CHECK(a.counters().ekf_rejected == 0);
      CHECK(b.counters().ekf_rejected == 0);
    }
  }
}

TEST_CASE("UKF: non-finite input is rejected and the last good state kept, as with the EKF") {
  Feed f;
  EstimatorConfig cfg;
  cfg.ekf.kind = FilterKind::kUkf;
  Estimator est(f.robot, cfg);
  StateEstimate out, good;
  for (int k = 0; k < 300; ++k) {
    est.add_imu(f.imu(k));
    est.process_joints(f.joints(est, k), good);
  }
  JointSample bad = f.joints(est, 300);
  bad.qd_a_radps[0] = INFINITY;
  est.add_imu(f.imu(300));
  CHECK_FALSE(est.process_joints(bad, out));
  CHECK((out.flags & kFlagNonFinite) != 0);
  CHECK(out.xdd_ekf == good.xdd_ekf);
  CHECK(out.filter_kind == FilterKind::kUkf);
  ImuSample bi = f.imu(301);
  bi.f_S_mps2[0] = std::nan("");
  CHECK(est.add_imu(bi) == Estimator::ImuResult::kNonFinite);
  CHECK(est.process_joints(f.joints(est, 301), out));
  CHECK((out.flags & kFlagNonFinite) != 0);
  CHECK(out.xdd_ekf.allFinite());
  CHECK(est.counters().nonfinite == 2);
  CHECK(est.counters().ekf_rejected == 0);
  est.add_imu(f.imu(302));
  CHECK(est.process_joints(f.joints(est, 302), out));
  CHECK(out.flags == 0);
  CHECK(out.imu_seq == 302);
}

TEST_CASE("deterministic: the same input gives identical output") {
  for (int v = 0; v < 4; ++v) {
    const bool bias = v % 2;
    EstimatorConfig cfg;
    cfg.ekf.bias_states = bias;
    cfg.ekf.kind = v < 2 ? FilterKind::kEkf : FilterKind::kUkf;
    const RobotConfig robot = RobotConfig::imes_bench();
    Estimator e1(robot, cfg), e2(robot, cfg);
    synth::SensorSpec spec = synth::SensorSpec::spec_bias();
    spec.imu_delay_samples = 2;
    const synth::Run r1 = synth::simulate(e1, robot, spec, 0.8);
    const synth::Run r2 = synth::simulate(e2, robot, spec, 0.8);
    REQUIRE(r1.est.size() == r2.est.size());
    int differ = 0;
    for (size_t k = 0; k < r1.est.size(); ++k) differ += !same(r1.est[k], r2.est[k]);
    CHECK(differ == 0);
  }
}

TEST_CASE("bias states: better than off with spec bias, not worse without bias") {
  const RobotConfig robot = RobotConfig::imes_bench();
  auto nrmse = [&](bool states, bool biased) {
    EstimatorConfig cfg;
    cfg.ekf.bias_states = states;
    Estimator est(robot, cfg);
    const synth::SensorSpec spec = biased ? synth::SensorSpec::spec_bias() : synth::SensorSpec{};
    const auto f = synth::figures(synth::simulate(est, robot, spec, 3.2), false);
    return Vec3(f.nrmse[0], f.nrmse[1], est.counters().samples);
  };
  const Vec3 off_b = nrmse(false, true), on_b = nrmse(true, true);
  const Vec3 off_0 = nrmse(false, false), on_0 = nrmse(true, false);
  for (int a = 0; a < 2; ++a) {
    CHECK(on_b[a] < 0.8 * off_b[a]);
    CHECK(on_0[a] < 1.1 * off_0[a]);
  }
}
