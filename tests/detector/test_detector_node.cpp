// Service-level test of the detector process's node over memq:// (in-process LCM).
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "detector_node.h"
#include "detector_yaml.h"
#include "reflex/core/estimator.h"
#include "reflex/config/robot_yaml.h"
#include "detector_synth.h"

using namespace reflex;
using core::Vec3;

namespace {
struct Sink {
  std::vector<reflex::wrench_t> wrenches;
  std::vector<reflex::contact_t> contacts;
  std::vector<std::string> order;  // channel of each message in arrival order
  void on_wrench(const lcm::ReceiveBuffer*, const std::string& ch, const reflex::wrench_t* m) {
    wrenches.push_back(*m);
    order.push_back(ch);
  }
  void on_contact(const lcm::ReceiveBuffer*, const std::string& ch, const reflex::contact_t* m) {
    contacts.push_back(*m);
    order.push_back(ch);
  }
};

reflex::state_t make_state(const core::Model& m, core::Workspace& ws, int k, const Vec3& F) {
  const synth::State s = synth::traj(k * 1e-3);
  const Vec3 tau = synth::motor_torque(m, ws, s, F);
  reflex::state_t st{};
  st.utime = 1000LL * k;
  st.seq = k;
  st.answers_seq = 1000 + k;  // the joints seq, distinct from the estimator's own counter
  st.imu_seq = k;
  st.publish_mono_us = 0;
  for (int a = 0; a < 3; ++a) {
    st.x_E[a] = s.x[a];
    st.xd_E[a] = s.xd[a];
    st.xdd_ekf[a] = s.xdd[a];
    st.xdd_numeric[a] = s.xdd[a];
    st.tau_m_Nm[a] = tau[a];
  }
  st.n_states = 9;
  st.p_diag.assign(9, 0.01);
  st.fk_status = 0;
  st.observable = true;
  st.obs_min_sv = 1.0;
  st.imu_fresh = true;
  st.flags = 0;
  return st;
}

void drain(lcm::LCM& l) {
  while (l.handleTimeout(0) > 0) {
  }
}
}  // namespace

TEST_CASE("detector node over memq: a wrench per state, contact before wrench, bad input counted",
          "[detector][service]") {
  lcm::LCM l("memq://");
  REQUIRE(l.good());
  const core::Model model(core::RobotConfig::imes_bench());
  core::Workspace ws;
  detector::DetectorNode node(l, model, core::DetectorConfig{});
  Sink sink;
  l.subscribe(service::channel::kWrench, &Sink::on_wrench, &sink);
  l.subscribe(service::channel::kContact, &Sink::on_contact, &sink);

  const int k_step = 200, n = 260;
  for (int k = 0; k < n; ++k) {
    const reflex::state_t st = make_state(model, ws, k, k >= k_step ? Vec3(0.0, -40.0, 0.0) : Vec3::Zero());
    l.publish(service::channel::kState, &st);
    drain(l);
  }
  REQUIRE(sink.wrenches.size() == static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    const auto& w = sink.wrenches[k];
    REQUIRE(w.answers_seq == 1000 + k);
    REQUIRE(w.utime == 1000LL * k);
    REQUIRE(w.n_methods == 7);
    REQUIRE(w.methods[0].method == "direct_ekf");
    REQUIRE(w.methods[4].method == "mo_k135");
    REQUIRE(w.methods[0].threshold[0] == 7.5);
    REQUIRE(w.methods[0].exceeded[1] == (k >= k_step));
    // The detector names its primary method (the safety has no key of its own) and passes the
    // state's flags on (the safety reads no REFLEX_STATE).
    REQUIRE(w.primary == 0);
    REQUIRE(w.methods[static_cast<std::size_t>(w.primary)].method == "direct_ekf");
    REQUIRE(w.state_flags == 0);
  }
  REQUIRE(sink.wrenches[k_step].methods[0].wrench[1] == Approx(-40.0).margin(1e-6));
  REQUIRE(!sink.contacts.empty());
  const auto& c = sink.contacts.front();
  REQUIRE(c.method == "direct_ekf");
  REQUIRE(c.primary);
  REQUIRE(c.answers_seq == 1000 + k_step);
  REQUIRE(c.utime == 1000LL * k_step);
  REQUIRE(c.axis == 1);
  REQUIRE(c.wrench[1] == Approx(-40.0).margin(1e-6));
  REQUIRE(c.threshold[1] == 7.5);
  // The detection sample's platform velocity (RELEASE reverses it), not the completing sample's.
  {
    core::Workspace ws2;
    const reflex::state_t sk = make_state(model, ws2, k_step, Vec3::Zero());
    const reflex::state_t sk5 = make_state(model, ws2, k_step + 5, Vec3::Zero());
    for (int a = 0; a < 3; ++a) REQUIRE(c.xd_E[a] == sk.xd_E[a]);
    REQUIRE(c.xd_E[0] != sk5.xd_E[0]);
  }
  REQUIRE((c.contact_class == "collision" || c.contact_class == "clamping"));
  REQUIRE(c.body != "");
  for (const auto& e : sink.contacts)
    if (e.method != "direct_ekf") REQUIRE(!e.primary);
  // The contact describing sample k_step went out when its 5 ms isolation window closed, before
  // the wrench of sample k_step + 5 (the wrench of k_step itself already carried the exceeded flag).
  std::size_t i_contact = 0, i_wrench = 0, i_wrench_prev = 0;
  for (std::size_t i = 0, nw = 0; i < sink.order.size(); ++i) {
    if (sink.order[i] == service::channel::kWrench) {
      if (nw == static_cast<std::size_t>(k_step + 4)) i_wrench_prev = i;
      if (nw == static_cast<std::size_t>(k_step + 5)) i_wrench = i;
      ++nw;
    }
    if (sink.order[i] == service::channel::kContact && i_contact == 0) i_contact = i;
  }
  REQUIRE(i_wrench_prev < i_contact);
  REQUIRE(i_contact < i_wrench);

  // Malformed bytes: counted, nothing published, no crash.
  const std::size_t nw = sink.wrenches.size();
  const char junk[] = "not an lcm message";
  l.publish(service::channel::kState, junk, sizeof junk);
  drain(l);
  REQUIRE(node.counter(node.c_malformed) == 1);
  REQUIRE(sink.wrenches.size() == nw);

  // Non-finite state: answered with NaN wrenches (the safety service fails safe on them).
  reflex::state_t bad = make_state(model, ws, n, Vec3::Zero());
  bad.xd_E[0] = NAN;
  l.publish(service::channel::kState, &bad);
  drain(l);
  REQUIRE(node.counter(node.c_nonfinite) == 1);
  REQUIRE(sink.wrenches.size() == nw + 1);
  REQUIRE(std::isnan(sink.wrenches.back().methods[0].wrench[0]));
  REQUIRE(sink.wrenches.back().answers_seq == 1000 + n);
  REQUIRE(node.status().state() == +reflex::status_t::FAULT);

  // A repeated seq is dropped (out of order).
  l.publish(service::channel::kState, &bad);
  drain(l);
  REQUIRE(node.counter(node.c_out_of_order) == 1);
  REQUIRE(sink.wrenches.size() == nw + 1);
}

TEST_CASE("detector node: with isolation_delay_s 0 the contact precedes its sample's wrench",
          "[detector][service]") {
  lcm::LCM l("memq://");
  const core::Model model(core::RobotConfig::imes_bench());
  core::Workspace ws;
  core::DetectorConfig cfg;
  cfg.isolation_delay_s = 0.0;
  detector::DetectorNode node(l, model, cfg);
  Sink sink;
  l.subscribe(service::channel::kWrench, &Sink::on_wrench, &sink);
  l.subscribe(service::channel::kContact, &Sink::on_contact, &sink);
  for (int k = 0; k < 60; ++k) {
    const reflex::state_t st = make_state(model, ws, k, k >= 50 ? Vec3(30.0, 0.0, 0.0) : Vec3::Zero());
    l.publish(service::channel::kState, &st);
    drain(l);
  }
  REQUIRE(!sink.contacts.empty());
  REQUIRE(sink.contacts.front().answers_seq == 1050);
  // order: 50 wrenches (0..49), then the contacts of sample 50 (direct_ekf, direct_numeric),
  // then wrench 50
  REQUIRE(sink.order[50] == service::channel::kContact);
  REQUIRE(sink.order[51] == service::channel::kContact);
  REQUIRE(sink.order[52] == service::channel::kWrench);
  REQUIRE(sink.wrenches[50].answers_seq == 1050);
}

TEST_CASE("detector node: the estimator's STALE status makes the detector STALE", "[detector][service]") {
  lcm::LCM l("memq://");
  const core::Model model(core::RobotConfig::imes_bench());
  detector::DetectorNode node(l, model, core::DetectorConfig{});
  reflex::status_t s{};
  s.service = "estimator";
  s.state = reflex::status_t::STALE;
  s.detail = "no joints for 10 ms";
  s.n_counters = 0;
  l.publish(service::channel::kStatus, &s);
  drain(l);
  REQUIRE(node.status().state() == +reflex::status_t::STALE);
  REQUIRE(node.status().msg().detail.find("estimator") != std::string::npos);
}

TEST_CASE("detector config YAML: shipped file loads, unknown keys and bad values are rejected",
          "[detector][config]") {
  const std::string root = REFLEX_SOURCE_DIR;
  const core::DetectorConfig c = detector::load_detector_config(root + "/config/detector.yaml");
  REQUIRE(c.thresholds.size() == 7);
  REQUIRE(c.thresholds.at("direct_ekf")[0] > 0.0);
  REQUIRE(c.coulomb_smoothing_radps == 0.03);
  REQUIRE(c.mo_gains_per_s.size() == 5);
  REQUIRE_THROWS_WITH(detector::load_detector_config(root + "/config/detector.yaml", {"bogus=1"}),
                      Catch::Contains("bogus"));
  REQUIRE_THROWS_WITH(
      detector::load_detector_config(root + "/config/detector.yaml", {"thresholds.mo_k135=[1, 2]"}),
      Catch::Contains("thresholds.mo_k135"));
  // A file's thresholds must name bank methods: the shipped file names mo_k100 .. mo_k500.
  REQUIRE_THROWS_WITH(
      detector::load_detector_config(root + "/config/detector.yaml", {"mo_gains_per_s=[20, 50]"}),
      Catch::Contains("thresholds.mo_k"));
  // Defaults only: the defaults of methods not in the bank are dropped, new ones required.
  REQUIRE_THROWS_WITH(detector::load_detector_config("", {"mo_gains_per_s=[20, 50]"}),
                      Catch::Contains("thresholds.mo_k50"));
  const core::DetectorConfig c2 = detector::load_detector_config(
      "", {"mo_gains_per_s=[20, 50]", "thresholds.mo_k50=[20, 20, 1]"});
  REQUIRE(c2.thresholds.count("mo_k500") == 0);
  REQUIRE(c2.thresholds.at("mo_k50") == Vec3(20, 20, 1));
  // The writer's text reads back to the same config.
  const std::string tmp = std::string("/tmp/reflex_test_detector_") + std::to_string(::getpid()) + ".yaml";
  config::write_file_atomic(tmp, core::detector_config_yaml(c2, "round trip"));
  const core::DetectorConfig c3 = detector::load_detector_config(tmp);
  std::remove(tmp.c_str());
  REQUIRE(c3.thresholds == c2.thresholds);
  REQUIRE(c3.mo_gains_per_s == c2.mo_gains_per_s);
  REQUIRE(c3.isolation.platform_max_radius_m == c2.isolation.platform_max_radius_m);
}

TEST_CASE("detector config YAML: a time key without a physical bound is refused with file and key",
          "[detector][config]") {
  const std::string file = std::string(REFLEX_SOURCE_DIR) + "/config/detector.yaml";
  std::string msg;
  try {
    detector::load_detector_config(file, {"episode_clear_s=1e300"});
  } catch (const config::ConfigError& e) {
    msg = e.what();
  }
  CHECK(msg.find(file) == 0);
  CHECK(msg.find("'episode_clear_s'") != std::string::npos);
  CHECK(msg.find("(0, 10]") != std::string::npos);
  CHECK(msg.find("1e+300") != std::string::npos);
  REQUIRE_THROWS_WITH(detector::load_detector_config(file, {"max_dt_s=5"}), Catch::Contains("max_dt_s"));
  REQUIRE_THROWS_WITH(detector::load_detector_config(file, {"thresholds.mo_k135=[1e12, 1, 1]"}),
                      Catch::Contains("thresholds.mo_k135"));
}

// Plausibility and faults (issue 19, findings 6 and 7).
namespace {
struct Bench {
  lcm::LCM l{"memq://"};
  const core::Model model{core::RobotConfig::imes_bench()};
  core::Workspace ws;
  std::unique_ptr<detector::DetectorNode> node;
  Sink sink;
  explicit Bench(const core::DetectorConfig& cfg = {}) {
    node = std::make_unique<detector::DetectorNode>(l, model, cfg);
    l.subscribe(service::channel::kWrench, &Sink::on_wrench, &sink);
    l.subscribe(service::channel::kContact, &Sink::on_contact, &sink);
  }
  void state(int k, const Vec3& F = Vec3::Zero()) {
    const reflex::state_t st = make_state(model, ws, k, F);
    l.publish(service::channel::kState, &st);
    drain(l);
  }
  void status(const char* service, std::int8_t state, const char* detail) {
    reflex::status_t s{};
    s.service = service;
    s.state = state;
    s.detail = detail;
    s.n_counters = 0;
    l.publish(service::channel::kStatus, &s);
    drain(l);
  }
};
}  // namespace

TEST_CASE("detector node: a junk state is rejected and counted, the next one is evaluated",
          "[detector][service][plausibility]") {
  Bench b;
  for (int k = 0; k < 100; ++k) b.state(k);
  reflex::state_t junk = make_state(b.model, b.ws, 100, Vec3::Zero());
  junk.seq = 1000000000000000000LL;
  junk.utime = 8000000000000000000LL;
  b.l.publish(service::channel::kState, &junk);
  drain(b.l);
  REQUIRE(b.sink.wrenches.size() == 100);  // nothing answers it
  // A duplicated state datagram: counted, no second wrench, no fault.
  const reflex::state_t dup = make_state(b.model, b.ws, 99, Vec3::Zero());
  b.l.publish(service::channel::kState, &dup);
  drain(b.l);
  REQUIRE(b.sink.wrenches.size() == 100);
  // Recovery: the next valid states are evaluated (before issue 19 the detector stayed wedged
  // on utime 8e18 while reporting OK), a contact among them is detected.
  for (int k = 100; k < 160; ++k) b.state(k, k >= 150 ? Vec3(0.0, 40.0, 0.0) : Vec3::Zero());
  REQUIRE(b.sink.wrenches.size() == 160);
  REQUIRE(b.sink.wrenches.back().answers_seq == 1159);
  REQUIRE(!b.sink.contacts.empty());
  REQUIRE(b.sink.contacts.front().answers_seq == 1150);
  REQUIRE(b.node->counter(b.node->c_implausible) == 1);
  REQUIRE(b.node->counter(b.node->c_duplicates) == 1);
  b.node->tick(service::mono_us());
  REQUIRE(b.node->status().state() == +reflex::status_t::OK);
  REQUIRE(b.node->status().msg().detail.find("REFLEX_STATE: 1 implausible") != std::string::npos);
}

TEST_CASE("detector node: a state carrying a rejected sensor sample is a fault, never a contact",
          "[detector][service][faults]") {
  Bench b;
  for (int k = 0; k < 100; ++k) b.state(k);
  // The estimator rejected a NaN joint sample with finite torques: it passes the last good pose
  // with the new sample's torques and flags it. Evaluated, torques that do not belong to the pose
  // read as a contact.
  reflex::state_t st = make_state(b.model, b.ws, 100, Vec3::Zero());
  const double tau_bad[3] = {8.0, -8.0, 8.0};  // [Nm]
  for (int a = 0; a < 3; ++a) st.tau_m_Nm[a] = tau_bad[a];
  st.flags = core::kFlagNonFinite;
  b.l.publish(service::channel::kState, &st);
  drain(b.l);
  REQUIRE(b.sink.wrenches.size() == 101);
  // The flag goes on to the safety in the wrench (its sensor-fault stop; it reads no state).
  REQUIRE(b.sink.wrenches.back().state_flags == core::kFlagNonFinite);
  REQUIRE(b.sink.wrenches[99].state_flags == 0);
  for (const auto& e : b.sink.wrenches.back().methods) {
    REQUIRE(std::isnan(e.wrench[0]));
    REQUIRE(!e.exceeded[0]);
  }
  REQUIRE(b.node->status().state() == +reflex::status_t::FAULT);
  REQUIRE(b.node->status().msg().detail.find("rejected the sensor sample of joints seq 1100") !=
          std::string::npos);
  for (int k = 101; k < 120; ++k) b.state(k);
  REQUIRE(b.sink.contacts.empty());
  REQUIRE(b.node->status().state() == +reflex::status_t::OK);
  REQUIRE(std::isfinite(b.sink.wrenches.back().methods[0].wrench[0]));
  // Evaluating that sample would have been a detection (the check can fail):
  core::Detector det(b.model, core::DetectorConfig{});
  core::DetectorOutput out;
  core::DetectorInput in;
  for (int a = 0; a < 3; ++a) {
    in.x_E[a] = st.x_E[a];
    in.xd_E[a] = st.xd_E[a];
    in.xdd_ekf[a] = in.xdd_numeric[a] = st.xdd_ekf[a];
    in.tau_m_Nm[a] = tau_bad[a];
  }
  det.step(in, out);
  REQUIRE(out.m[0].axis >= 0);
}

TEST_CASE("detector node: braking on a stop the detector did not cause is not evaluated",
          "[detector][service][faults]") {
  core::DetectorConfig cfg;
  cfg.upstream_stop_window_s = 0.05;
  Bench b(cfg);
  b.status("bridge", reflex::status_t::OK, "running");
  for (int k = 0; k < 100; ++k) b.state(k);
  // The robot side stops on its own (watchdog): the next 50 ms of samples are not evaluated, a
  // "contact" among them (the braking transient) gives no event and no exceeded flag.
  b.status("bridge", reflex::status_t::STOPPED, "watchdog: no valid safety command for 10 ms");
  for (int k = 100; k < 150; ++k) b.state(k, Vec3(0.0, 40.0, 0.0));
  REQUIRE(b.sink.contacts.empty());
  for (int k = 100; k < 150; ++k) {
    REQUIRE(std::isnan(b.sink.wrenches[k].methods[0].wrench[1]));
    REQUIRE(!b.sink.wrenches[k].methods[0].exceeded[1]);
  }
  REQUIRE(b.node->counter(b.node->c_not_evaluated) == 50);
  REQUIRE(b.node->status().msg().detail.find("not evaluated") != std::string::npos);
  // After the window: evaluated again (a real contact now is detected).
  for (int k = 150; k < 170; ++k) b.state(k, Vec3(0.0, 40.0, 0.0));
  REQUIRE(!b.sink.contacts.empty());
  REQUIRE(b.sink.contacts.front().answers_seq == 1150);
  REQUIRE(b.node->status().state() == +reflex::status_t::OK);

  // A stop following the detector's own detection (primary episode open) is evaluated as usual.
  Bench c(cfg);
  c.status("bridge", reflex::status_t::OK, "running");
  for (int k = 0; k < 100; ++k) c.state(k, k >= 90 ? Vec3(0.0, 40.0, 0.0) : Vec3::Zero());
  c.status("bridge", reflex::status_t::STOPPED, "RETRACT by safety");
  for (int k = 100; k < 110; ++k) c.state(k, Vec3(0.0, 40.0, 0.0));
  REQUIRE(c.node->counter(c.node->c_not_evaluated) == 0);
  REQUIRE(std::isfinite(c.sink.wrenches.back().methods[0].wrench[1]));
  // The safety's fault stop (FAULT) is a stop the detector did not cause, whatever is open.
  c.status("safety", reflex::status_t::FAULT, "REACTING (latched): upstream estimator STALE");
  c.state(110, Vec3(0.0, 40.0, 0.0));
  REQUIRE(c.node->counter(c.node->c_not_evaluated) == 1);
}

TEST_CASE("detector node: a second, interleaved state stream is named (FAULT)",
          "[detector][service][plausibility]") {
  Bench b;
  for (int k = 0; k < 1200; ++k) b.state(k);
  for (int i = 0; i < 5; ++i) {
    b.state(2 + i);  // another estimator's progression
    b.state(1200 + i);
  }
  REQUIRE(b.sink.wrenches.size() == 1205);
  REQUIRE(b.node->status().state() == +reflex::status_t::FAULT);
  REQUIRE(b.node->status().msg().detail.find("second stream") != std::string::npos);
  for (int k = 1205; k < 2207; ++k) b.state(k);  // a second of samples without it
  REQUIRE(b.node->status().state() == +reflex::status_t::OK);
}

TEST_CASE("detector node: a stop of a robot at rest opens no not-evaluated window (start-up hold)",
          "[detector][service][faults]") {
  // Seen in CI on a loaded machine: the detector's first wrench came after the safety's start-up
  // budget, the safety answered that sample with STOP (not armed yet), the bridge reported
  // STOPPED, the detector stopped evaluating for upstream_stop_window_s and its NaN wrenches
  // latched a "non-finite wrench" fault before the robot ever moved.
  core::DetectorConfig cfg;
  cfg.upstream_stop_window_s = 0.05;
  Bench b(cfg);
  b.status("bridge", reflex::status_t::OK, "running contact_free_rectangle (lockstep)");
  b.status("bridge", reflex::status_t::STOPPED, "STOP by safety (answers seq 0): ");  // before any state
  auto rest = [&](int k) {
    reflex::state_t st = make_state(b.model, b.ws, 0, Vec3::Zero());
    st.utime = 1000LL * k;
    st.seq = k;
    st.answers_seq = 1000 + k;
    for (int a = 0; a < 3; ++a) st.xd_E[a] = st.xdd_ekf[a] = st.xdd_numeric[a] = 0.0;
    b.l.publish(service::channel::kState, &st);
    drain(b.l);
  };
  for (int k = 0; k < 5; ++k) rest(k);
  b.status("bridge", reflex::status_t::OK, "running: resumed on RUN");
  b.status("bridge", reflex::status_t::STOPPED, "STOP by safety (answers seq 5): ");  // at rest
  for (int k = 5; k < 10; ++k) rest(k);
  REQUIRE(b.node->counter(b.node->c_not_evaluated) == 0);
  REQUIRE(b.node->counter(b.node->c_stops_at_rest) == 2);
  REQUIRE(b.node->counter(b.node->c_upstream_stops) == 0);
  for (const auto& w : b.sink.wrenches) REQUIRE(std::isfinite(w.methods[0].wrench[0]));
  // Moving, the same stop opens the window (the braking transient is masked).
  for (int k = 10; k < 20; ++k) b.state(k);
  b.status("bridge", reflex::status_t::OK, "running: resumed on RUN");
  b.status("bridge", reflex::status_t::STOPPED, "STOP by safety (answers seq 20): ");
  b.state(20);
  REQUIRE(b.node->counter(b.node->c_upstream_stops) == 1);
  REQUIRE(b.node->counter(b.node->c_not_evaluated) == 1);
}
