// The estimator service over memq:// (in-process LCM): one REFLEX_STATE per joint sample,
// pass-through fields, malformed / non-finite input, staleness and status, config files.
#include <cstdlib>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "estimator_node.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/status_t.hpp"
#include "estimator_synth.h"

using namespace reflex;

namespace {

const std::string kSrc = REFLEX_SOURCE_DIR;

struct Sink {
  std::vector<state_t> states;
  std::vector<status_t> statuses;
  void on_state(const lcm::ReceiveBuffer*, const std::string&, const state_t* m) {
    states.push_back(*m);
  }
  void on_status(const lcm::ReceiveBuffer*, const std::string&, const status_t* m) {
    statuses.push_back(*m);
  }
};

void drain(lcm::LCM& lcm) {
  while (lcm.handleTimeout(0) > 0) {
  }
}

std::int64_t counter(const status_t& s, const std::string& name) {
  for (int i = 0; i < s.n_counters; ++i)
    if (s.counter_names[i] == name) return s.counter_values[i];
  FAIL("no counter " << name);
  return -1;
}

// The IMU message of sample k on `traj` (the robot file's mounting and gravity, no noise).
imu_t imu_message(const core::RobotConfig& robot, const synth::Rectangle& traj, int k) {
  const auto ts = traj.at(k * 1e-3);
  imu_t m{};
  m.utime = 1000000 + k * 1000;
  m.seq = k;
  core::Vec3 w, f;
  core::imu_output<double>(ts.x, ts.xd, ts.xdd, robot.imu.position_m,
                           robot.imu.euler_xyz_deg * synth::kDeg, robot.dynamics.gravity_mps2, w, f);
  for (int i = 0; i < 3; ++i) {
    m.f_S_mps2[i] = f[i];
    m.omega_S_radps[i] = w[i];
  }
  return m;
}

struct Rig {
  lcm::LCM lcm{"memq://"};
  core::RobotConfig robot = config::load_robot(kSrc + "/config/robots/imes_bench.yaml");
  estimator::ServiceConfig cfg = estimator::load_estimator_config(kSrc + "/config/estimator.yaml", {});
  Sink sink;
  std::unique_ptr<estimator::EstimatorNode> node;
  synth::Rectangle traj;
  Rig() {
    REQUIRE(lcm.good());
    node = std::make_unique<estimator::EstimatorNode>(lcm, robot, cfg);
    lcm.subscribe(service::channel::kState, &Sink::on_state, &sink);
    lcm.subscribe(service::channel::kStatus, &Sink::on_status, &sink);
  }
  joints_t joints(int k) {
    const auto ts = traj.at(k * 1e-3);
    core::Vec9 q;
    node->estimator().model().inverse_kinematics(ts.x, q);
    joints_t j{};
    j.utime = 1000000 + k * 1000;
    j.seq = k;
    j.publish_mono_us = service::mono_us();
    for (int i = 0; i < 3; ++i) {
      j.q_a_rad[i] = q[3 * i];
      j.tau_m_Nm[i] = 0.5 * i + k;
    }
    return j;
  }
  imu_t imu(int k) { return imu_message(robot, traj, k); }
  void step(int k, bool with_imu = true) {
    if (with_imu) {
      const imu_t m = imu(k);
      lcm.publish(service::channel::kImu, &m);
    }
    const joints_t j = joints(k);
    lcm.publish(service::channel::kJoints, &j);
    drain(lcm);
  }
};

}  // namespace

TEST_CASE("service: one state per joint sample, paired by utime, fields passed through") {
  Rig rig;
  for (int k = 0; k < 300; ++k) rig.step(k);
  REQUIRE(rig.sink.states.size() == 300);
  const state_t& s = rig.sink.states.back();
  CHECK(s.answers_seq == 299);
  CHECK(s.utime == 1000000 + 299 * 1000);
  CHECK(s.seq == 299);
  CHECK(s.imu_seq == 299);
  CHECK(s.tau_m_Nm[2] == Approx(300.0));
  CHECK(s.n_states == 15);  // the default config/estimator.yaml has the IMU bias states
  CHECK(s.filter_kind == int(state_t::EKF));
  CHECK(s.p_diag.size() == 15);
  CHECK(s.fk_status == 0);
  CHECK(s.observable);
  CHECK(s.obs_min_sv > 0.0);
  CHECK(s.imu_fresh);
  CHECK(s.flags == 0);
  const auto ts = rig.traj.at(0.299);
  CHECK(std::abs(s.x_E[0] - ts.x[0]) < 1e-9);
  CHECK(std::abs(s.xdd_ekf[0] - ts.xdd[0]) < 0.3);
  REQUIRE(!rig.sink.statuses.empty());  // published on the change to OK
  rig.node->status().publish();
  drain(rig.lcm);
  const status_t& st = rig.sink.statuses.back();
  CHECK(st.service == "estimator");
  CHECK(st.state == int(status_t::OK));
  CHECK(counter(st, "samples") == 300);
  CHECK(counter(st, "imu_samples") == 300);
  CHECK(counter(st, "published") == 300);
}

TEST_CASE("service: malformed messages counted and ignored, non-finite flagged, gaps counted") {
  Rig rig;
  for (int k = 0; k < 50; ++k) rig.step(k);
  const std::vector<std::uint8_t> junk{1, 2, 3, 4, 5, 6, 7};
  rig.lcm.publish(service::channel::kJoints, junk.data(), junk.size());
  rig.lcm.publish(service::channel::kImu, junk.data(), junk.size());
  drain(rig.lcm);
  CHECK(rig.node->malformed() == 2);
  CHECK(rig.sink.states.size() == 50);
  joints_t bad = rig.joints(50);
  bad.qd_a_radps[0] = std::nan("");
  rig.lcm.publish(service::channel::kJoints, &bad);
  drain(rig.lcm);
  REQUIRE(rig.sink.states.size() == 51);
  CHECK((rig.sink.states.back().flags & core::kFlagNonFinite) != 0);
  CHECK(rig.sink.states.back().x_E[0] == rig.sink.states[49].x_E[0]);
  for (int k = 55; k < 60; ++k) rig.step(k);  // 51..54 lost
  CHECK((rig.sink.states[51].flags & core::kFlagSeqGap) != 0);
  rig.node->status().publish();
  drain(rig.lcm);
  const status_t& st = rig.sink.statuses.back();
  CHECK(counter(st, "malformed") == 2);
  CHECK(counter(st, "nonfinite_rejected") == 1);
  CHECK(counter(st, "seq_gaps") == 4);
}

TEST_CASE("service: STALE without joint samples or without IMU") {
  Rig rig;  // service.input_timeout_ms = 100 (config/estimator.yaml)
  for (int k = 0; k < 30; ++k) rig.step(k);
  rig.node->tick(service::mono_us());
  CHECK(rig.node->status().state() == int(status_t::OK));
  rig.node->tick(service::mono_us() + 200000);  // 200 ms later, nothing came
  CHECK(rig.node->status().state() == int(status_t::STALE));
  for (int k = 30; k < 60; ++k) rig.step(k, false);  // IMU gone
  CHECK(rig.node->status().state() == int(status_t::STALE));
  CHECK((rig.sink.states.back().flags & core::kFlagStale) != 0);
  for (int k = 60; k < 62; ++k) rig.step(k);
  CHECK(rig.node->status().state() == int(status_t::OK));
}

TEST_CASE("service: deterministic, the same input messages give identical states") {
  Rig a, b;
  for (int k = 0; k < 200; ++k) {
    a.step(k);
    b.step(k);
  }
  REQUIRE(a.sink.states.size() == 200);
  REQUIRE(b.sink.states.size() == 200);
  int differ = 0;
  for (size_t i = 0; i < a.sink.states.size(); ++i) {
    state_t x = a.sink.states[i], y = b.sink.states[i];
    x.publish_mono_us = y.publish_mono_us = 0;  // wall clock, the only non-deterministic field
    std::vector<std::uint8_t> bx(x.getEncodedSize()), by(y.getEncodedSize());
    x.encode(bx.data(), 0, static_cast<int>(bx.size()));
    y.encode(by.data(), 0, static_cast<int>(by.size()));
    differ += (bx != by);
  }
  CHECK(differ == 0);
}

TEST_CASE("service config: the shipped files load, unknown keys and bad values are refused") {
  // The default: bias states with the spec-derived R (issue 18); the paper's filter for comparison.
  const auto c = estimator::load_estimator_config(kSrc + "/config/estimator.yaml", {});
  CHECK(c.est.ekf.bias_states);
  CHECK(c.est.ekf.q_acc[0] == 1.0);
  CHECK(c.est.ekf.r_acc[0] == 1.6e-3);
  const auto p = estimator::load_estimator_config(kSrc + "/config/estimator_paper.yaml", {});
  CHECK(p.est.ekf.q_acc[0] == 1e5);
  CHECK(p.est.ekf.r_pose[0] == 0.12);
  CHECK_FALSE(p.est.ekf.bias_states);
  const auto s = estimator::load_estimator_config("", {"pairing.imu_delay_ms=3", "ekf.p0=0.2"});
  CHECK(s.est.imu_delay_ms == 3.0);
  CHECK(s.est.ekf.p0 == 0.2);
  CHECK_THROWS_WITH(estimator::load_estimator_config("", {"ekf.q_acccc=1"}),
                    Catch::Contains("q_acccc"));
  CHECK_THROWS_WITH(estimator::load_estimator_config("", {"ekf.r_pose=[1, -1, 1]"}),
                    Catch::Contains("r_pose"));
  CHECK_THROWS_WITH(estimator::load_estimator_config("", {"ekf.r_pose=[1, 1]"}),
                    Catch::Contains("r_pose"));
  CHECK_THROWS_WITH(estimator::load_estimator_config("", {"pairing.imu_delay_ms=30"}),
                    Catch::Contains("history_samples"));
  CHECK_THROWS(estimator::load_estimator_config("/nonexistent/estimator.yaml", {}));
  CHECK(c.est.ekf.kind == core::FilterKind::kEkf);
  CHECK(p.est.ekf.kind == core::FilterKind::kEkf);
  const auto u = estimator::load_estimator_config(kSrc + "/config/estimator.yaml",
                                                  {"ekf.kind=ukf", "ekf.ukf_alpha=0.5"});
  CHECK(u.est.ekf.kind == core::FilterKind::kUkf);
  CHECK(u.est.ekf.ukf_alpha == 0.5);
  CHECK(u.est.ekf.bias_states);
  CHECK_THROWS_WITH(estimator::load_estimator_config(kSrc + "/config/estimator.yaml", {"ekf.kind=ufk"}),
                    Catch::Contains(kSrc + "/config/estimator.yaml") &&
                        Catch::Contains("key 'ekf.kind'") && Catch::Contains("ekf|ukf") &&
                        Catch::Contains("'ufk'"));
  CHECK_THROWS_WITH(estimator::load_estimator_config("", {"ekf.ukf_alpha=0"}),
                    Catch::Contains("key 'ekf.ukf_alpha'"));
}

TEST_CASE("service: ekf.kind = ukf, the state says which filter (state_t.filter_kind, n_states)") {
  lcm::LCM lcm{"memq://"};
  REQUIRE(lcm.good());
  const core::RobotConfig robot = config::load_robot(kSrc + "/config/robots/imes_bench.yaml");
  estimator::ServiceConfig cfg =
      estimator::load_estimator_config(kSrc + "/config/estimator.yaml", {"ekf.kind=ukf"});
  Sink sink;
  estimator::EstimatorNode node(lcm, robot, cfg);
  lcm.subscribe(service::channel::kState, &Sink::on_state, &sink);
  synth::Rectangle traj;
  for (int k = 0; k < 300; ++k) {
    const auto ts = traj.at(k * 1e-3);
    const imu_t m = imu_message(robot, traj, k);
    lcm.publish(service::channel::kImu, &m);
    core::Vec9 q;
    node.estimator().model().inverse_kinematics(ts.x, q);
    joints_t j{};
    j.utime = m.utime;
    j.seq = k;
    for (int i = 0; i < 3; ++i) j.q_a_rad[i] = q[3 * i];
    lcm.publish(service::channel::kJoints, &j);
    drain(lcm);
  }
  REQUIRE(sink.states.size() == 300);
  const state_t& s = sink.states.back();
  CHECK(s.filter_kind == int(state_t::UKF));
  CHECK(s.n_states == 15);
  CHECK(s.p_diag.size() == 15);
  CHECK(s.flags == 0);
  CHECK(std::abs(s.xdd_ekf[0] - traj.at(0.299).xdd[0]) < 0.3);
}

TEST_CASE("service config: every numeric key has a finite upper bound, named when exceeded") {
  // one value beyond each key's documented upper bound (estimator_yaml.h, core/ekf.h, estimator.h)
  const char* cases[][2] = {
      {"ekf.sample_time_s=2", "ekf.sample_time_s"},
      {"ekf.p0=1e300", "ekf.p0"},
      {"ekf.q_pose=[1, 1e11, 1]", "ekf.q_pose[1]"},
      {"ekf.q_vel=[1e11, 1, 1]", "ekf.q_vel[0]"},
      {"ekf.q_acc=[1, 1, 1e300]", "ekf.q_acc[2]"},
      {"ekf.r_pose=[1e11, 1, 1]", "ekf.r_pose[0]"},
      {"ekf.r_gyro=[1e11, 1, 1]", "ekf.r_gyro[0]"},
      {"ekf.r_acc=[1e11, 1, 1]", "ekf.r_acc[0]"},
      {"ekf.p0_bias_acc=1e4", "ekf.p0_bias_acc"},
      {"ekf.p0_bias_gyro=1e4", "ekf.p0_bias_gyro"},
      {"ekf.q_bias_acc=2", "ekf.q_bias_acc"},
      {"ekf.q_bias_gyro=2", "ekf.q_bias_gyro"},
      {"ekf.observability_period=2000000", "ekf.observability_period"},
      {"ekf.observability_tol=2", "ekf.observability_tol"},
      {"ekf.ukf_alpha=1.5", "ekf.ukf_alpha"},
      {"ekf.ukf_beta=11", "ekf.ukf_beta"},
      {"ekf.ukf_kappa=101", "ekf.ukf_kappa"},
      {"numeric.cutoff_hz=1000", "numeric.cutoff_hz"},
      {"fk.max_iterations=5000", "fk.max_iterations"},
      {"fk.tolerance=1", "fk.tolerance"},
      {"pairing.imu_delay_ms=2000", "pairing.imu_delay_ms"},
      {"pairing.history_samples=1000", "pairing.history_samples"},
      {"pairing.imu_pair_tolerance_us=1e7", "pairing.imu_pair_tolerance_us"},
      {"pairing.imu_stale_ms=1e300", "pairing.imu_stale_ms"},
      {"pairing.max_gap_samples=2e9", "pairing.max_gap_samples"},
      {"service.input_timeout_ms=1e300", "service.input_timeout_ms"},
      {"service.max_input_age_ms=1e5", "service.max_input_age_ms"},
      {"service.status_period_ms=1e5", "service.status_period_ms"},
  };
  for (const auto& c : cases) {
    INFO(c[0]);
    CHECK_THROWS_WITH(estimator::load_estimator_config("", {c[0]}),
                      Catch::Contains(std::string("key '") + c[1] + "'"));
  }
  // the replay's widened timeout stays valid
  CHECK(estimator::load_estimator_config("", {"service.input_timeout_ms=60000"}).input_timeout_ms == 60000);
}

#ifdef REFLEX_ESTIMATOR_BIN
TEST_CASE("reflex-estimator answers --help and refuses a bad config with exit != 0") {
  const std::string bin = REFLEX_ESTIMATOR_BIN;
  CHECK(std::system((bin + " --help > /dev/null").c_str()) == 0);
  CHECK(std::system((bin + " --set ekf.nope=1 --lcm-url memq:// > /dev/null 2>&1").c_str()) != 0);
  CHECK(std::system((bin + " --bogus > /dev/null 2>&1").c_str()) != 0);
}
#endif

// Plausibility of the inputs (issue 19, finding 6).
TEST_CASE("service: a junk joints sample (utime 8e18, seq 1e18) is rejected; the next one is used") {
  Rig rig;
  for (int k = 0; k < 50; ++k) rig.step(k);
  joints_t junk = rig.joints(50);
  junk.seq = 1000000000000000000LL;
  junk.utime = 8000000000000000000LL;
  rig.lcm.publish(service::channel::kJoints, &junk);
  drain(rig.lcm);
  CHECK(rig.sink.states.size() == 50);  // no state for it
  for (int k = 50; k < 60; ++k) rig.step(k);
  REQUIRE(rig.sink.states.size() == 60);  // recovered on the next valid sample
  const state_t& s = rig.sink.states.back();
  CHECK(s.answers_seq == 59);
  CHECK(s.flags == 0);
  CHECK(s.imu_fresh);
  rig.node->tick(service::mono_us());
  rig.node->status().publish();
  drain(rig.lcm);
  const status_t& st = rig.sink.statuses.back();
  CHECK(st.state == int(status_t::OK));
  CHECK(counter(st, "joints_implausible") == 1);
  CHECK(counter(st, "samples") == 60);
  CHECK(st.detail.find("rejected input: REFLEX_JOINTS: 1 implausible") != std::string::npos);
  CHECK(st.detail.find("seq 1000000000000000000 utime 8000000000000000000 us") != std::string::npos);
  // Junk IMU likewise.
  imu_t bad = rig.imu(60);
  bad.utime = 8000000000000000000LL;
  rig.lcm.publish(service::channel::kImu, &bad);
  drain(rig.lcm);
  for (int k = 60; k < 70; ++k) rig.step(k);
  CHECK(rig.sink.states.back().imu_seq == 69);
  CHECK(rig.sink.states.back().flags == 0);
}

TEST_CASE("service: a duplicated joints datagram is counted, not a fault (was: STALE 'IMU stale')") {
  Rig rig;
  for (int k = 0; k < 50; ++k) rig.step(k);
  const joints_t j = rig.joints(49);  // the same sample again
  rig.lcm.publish(service::channel::kJoints, &j);
  drain(rig.lcm);
  CHECK(rig.sink.states.size() == 50);
  CHECK(rig.node->status().state() == int(status_t::OK));
  for (int k = 50; k < 60; ++k) rig.step(k);
  CHECK(rig.node->status().state() == int(status_t::OK));
  for (const auto& s : rig.sink.statuses) CHECK(s.state != int(status_t::STALE));
  rig.node->status().publish();
  drain(rig.lcm);
  CHECK(counter(rig.sink.statuses.back(), "joints_duplicates") == 1);
  CHECK(counter(rig.sink.statuses.back(), "stale") == 0);
}

TEST_CASE("service: a second, interleaved joints publisher is named (FAULT), not fused") {
  Rig rig;
  for (int k = 0; k < 1200; ++k) rig.step(k);
  // Another publisher with its own progression (seq 3.., 1 ms apart) between the real samples.
  for (int i = 0; i < 6; ++i) {
    joints_t other = rig.joints(3 + i);
    rig.lcm.publish(service::channel::kJoints, &other);
    rig.step(1200 + i);
  }
  REQUIRE(rig.sink.states.size() == 1206);  // only the real stream was estimated
  for (int i = 0; i < 6; ++i) CHECK(rig.sink.states[1200 + i].answers_seq == 1200 + i);
  CHECK(rig.node->status().state() == int(status_t::FAULT));
  CHECK(rig.node->status().msg().detail.find("second stream") != std::string::npos);
  CHECK(rig.node->status().msg().detail.find("REFLEX_JOINTS") != std::string::npos);
}

TEST_CASE("service: a restarted joints producer is re-anchored after three samples, filter anew") {
  Rig rig;
  for (int k = 0; k < 100; ++k) rig.step(k);
  // The producer restarts: seq and utime from 0 again (1 s behind the stream: implausible, until
  // three consistent samples show it is the stream now).
  auto restarted = [&](int k) {
    imu_t m = rig.imu(k);
    m.utime -= 1000000;
    m.seq += 0;
    joints_t j = rig.joints(k);
    j.utime -= 1000000;
    rig.lcm.publish(service::channel::kImu, &m);
    rig.lcm.publish(service::channel::kJoints, &j);
    drain(rig.lcm);
  };
  for (int k = 0; k < 2; ++k) restarted(k);
  CHECK(rig.sink.states.size() == 100);
  for (int k = 2; k < 40; ++k) restarted(k);
  REQUIRE(rig.sink.states.size() == 138);
  CHECK(rig.sink.states[100].answers_seq == 2);
  CHECK(rig.sink.states.back().answers_seq == 39);
  CHECK(rig.sink.states.back().utime == 39 * 1000);
  CHECK(rig.sink.states.back().flags == 0);
  rig.node->status().publish();
  drain(rig.lcm);
  const status_t& st = rig.sink.statuses.back();
  CHECK(counter(st, "joints_restarts") == 1);
  CHECK(counter(st, "filter_inits") == 2);
  INFO(st.detail);
  CHECK(st.detail.find("1 restarts") != std::string::npos);
}
