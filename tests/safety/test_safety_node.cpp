// Service-level test of the safety process's node over memq:// (in-process LCM).
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "reflex/contact_t.hpp"
#include "reflex/core/estimator.h"
#include "reflex/state_t.hpp"
#include "reflex/joints_t.hpp"
#include "reflex/reset_t.hpp"
#include "reflex/status_t.hpp"
#include "reflex/wrench_t.hpp"
#include "safety_node.h"
#include "safety_yaml.h"

using namespace reflex;

namespace {
struct Sink {
  std::vector<reflex::safety_cmd_t> cmds;
  std::vector<reflex::status_t> status;
  void on_cmd(const lcm::ReceiveBuffer*, const std::string&, const reflex::safety_cmd_t* m) {
    cmds.push_back(*m);
  }
  void on_status(const lcm::ReceiveBuffer*, const std::string&, const reflex::status_t* m) {
    if (m->service == "safety") status.push_back(*m);
  }
};

void drain(lcm::LCM& l) {
  while (l.handleTimeout(0) > 0) {
  }
}

reflex::joints_t joints(std::int64_t k) {
  reflex::joints_t j{};
  j.utime = 1000 * k;
  j.seq = k;
  return j;
}

reflex::wrench_t wrench(std::int64_t k, double fx) {
  reflex::wrench_t w{};
  w.utime = 1000 * k;
  w.seq = k + 77;
  w.answers_seq = k;
  const char* names[] = {"direct_ekf", "direct_numeric", "mo_k135"};
  for (const char* n : names) {
    reflex::wrench_entry_t e{};
    e.method = n;
    e.wrench[0] = fx;
    e.threshold[0] = 7.5;
    e.threshold[1] = 7.5;
    e.threshold[2] = 0.5;
    e.exceeded[0] = std::abs(fx) > 7.5;
    w.methods.push_back(e);
  }
  w.n_methods = static_cast<std::int16_t>(w.methods.size());
  return w;
}

// A safety node on its own memq instance with a sink for its commands and statuses; step()
// publishes sample k (joints, then the wrench fx) and dispatches.
struct Node {
  lcm::LCM l{"memq://"};
  std::unique_ptr<safety::SafetyNode> node;
  Sink sink;
  std::int64_t k = 0;
  explicit Node(const core::SafetyConfig& cfg = {}, bool lockstep = true) {
    node = std::make_unique<safety::SafetyNode>(l, cfg, lockstep);
    l.subscribe(service::channel::kSafety, &Sink::on_cmd, &sink);
    l.subscribe(service::channel::kStatus, &Sink::on_status, &sink);
  }
  // Publishes the joints of sample k (not dispatched).
  reflex::joints_t send_joints() {
    const auto j = joints(k);
    l.publish(service::channel::kJoints, &j);
    return j;
  }
  // The node's own deadline check now, then what it published.
  void tick_now() {
    node->tick(service::mono_us());
    drain(l);
  }
  // `count` commands so far, the last a STOP answering sample `seq` whose reason names `why`.
  void require_last_stop(std::size_t count, std::int64_t seq, const char* why) const {
    REQUIRE(sink.cmds.size() == count);
    REQUIRE(sink.cmds.back().answers_seq == seq);
    REQUIRE(sink.cmds.back().mode == +reflex::safety_cmd_t::STOP);
    REQUIRE(sink.cmds.back().reason.find(why) != std::string::npos);
  }
  void step(double fx = 1.0) {
    send_joints();
    const auto w = wrench(k, fx);
    l.publish(service::channel::kWrench, &w);
    drain(l);
    ++k;
  }
};
}  // namespace

TEST_CASE("safety node over memq: one answer per sample, contact reaction, refused reset, timeout",
          "[safety][service]") {
  core::SafetyConfig cfg;
  cfg.reaction_duration_s = 0.01;
  cfg.stale_wall_lockstep_us = 20000;  // short, so the test need not wait long
  Node n(cfg, /*lockstep=*/true);
  lcm::LCM& l = n.l;
  REQUIRE(l.good());
  safety::SafetyNode& node = *n.node;
  Sink& sink = n.sink;
  std::int64_t& k = n.k;
  auto step = [&](double fx) { n.step(fx); };
  for (int i = 0; i < 20; ++i) step(1.0);
  REQUIRE(sink.cmds.size() == 20);
  for (int i = 0; i < 20; ++i) {
    REQUIRE(sink.cmds[i].answers_seq == i);
    REQUIRE(sink.cmds[i].utime == 1000 * i);
    REQUIRE(sink.cmds[i].mode == +reflex::safety_cmd_t::RUN);
    REQUIRE(!sink.cmds[i].latched);
  }
  // Contact event (clamping) before the wrench of the sample.
  reflex::contact_t c{};
  c.utime = 1000 * k;
  c.answers_seq = k;
  c.method = "direct_ekf";
  c.primary = true;
  c.axis = 0;
  c.wrench[0] = 12.0;
  c.threshold[0] = 7.5;
  c.threshold[1] = 7.5;
  c.threshold[2] = 0.5;
  c.body = "chain1_link2";
  c.contact_class = "clamping";
  {
    // In the pipeline's order: joints k, the contact event describing k, its wrench.
    n.send_joints();
    l.publish(service::channel::kContact, &c);
    const auto w = wrench(k, 12.0);
    l.publish(service::channel::kWrench, &w);
    drain(l);
    ++k;
  }
  REQUIRE(sink.cmds.back().mode == +reflex::safety_cmd_t::RELEASE);
  REQUIRE(sink.cmds.back().latched);
  REQUIRE(sink.cmds.back().direction[0] == Approx(1.0));
  for (int i = 0; i < 15; ++i) step(12.0);
  REQUIRE(sink.cmds.back().mode == +reflex::safety_cmd_t::HOLD);
  // Reset while the detector still sees contact: refused, the reason on the status channel.
  reflex::reset_t r{};
  r.operator_name = "tester";
  r.reason = "try";
  l.publish(service::channel::kReset, &r);
  drain(l);
  REQUIRE(node.machine().state() == core::SafetyState::kHold);
  REQUIRE(!sink.status.empty());
  REQUIRE(sink.status.back().detail.find("refused") != std::string::npos);
  REQUIRE(sink.status.back().detail.find("still sees contact") != std::string::npos);
  step(0.0);
  l.publish(service::channel::kReset, &r);
  drain(l);
  REQUIRE(node.machine().state() == core::SafetyState::kRun);
  REQUIRE(sink.status.back().detail.find("accepted") != std::string::npos);
  step(0.0);
  REQUIRE(sink.cmds.back().mode == +reflex::safety_cmd_t::RUN);

  // Joints sample without a wrench: answered with STOP after the wall timeout.
  const std::size_t n_before = sink.cmds.size();
  n.send_joints();
  drain(l);
  node.tick(service::mono_us());
  drain(l);
  REQUIRE(sink.cmds.size() == n_before);
  const std::int64_t t0 = service::mono_us();
  while (service::mono_us() - t0 < 25000) {
  }
  node.tick(service::mono_us());
  drain(l);
  REQUIRE(sink.cmds.size() == n_before + 1);
  REQUIRE(sink.cmds.back().answers_seq == k);
  REQUIRE(sink.cmds.back().mode == +reflex::safety_cmd_t::STOP);
  REQUIRE(sink.cmds.back().latched);
  REQUIRE(node.status().state() == +reflex::status_t::FAULT);

  // Malformed input is counted, never fatal.
  const char junk[] = "junk";
  l.publish(service::channel::kWrench, junk, sizeof junk);
  l.publish(service::channel::kReset, junk, sizeof junk);
  drain(l);
  REQUIRE(node.malformed() == 2);
}

TEST_CASE("safety config YAML: shipped file loads; errors name the key", "[safety][config]") {
  const std::string root = REFLEX_SOURCE_DIR;
  const core::SafetyConfig c = safety::load_safety_config(root + "/config/safety.yaml");
  REQUIRE(!c.upstream_services.empty());
  REQUIRE(c.stale_sample_us == 8000);
  REQUIRE_THROWS_WITH(safety::load_safety_config(root + "/config/safety.yaml", {"clamping_reaction=wiggle"}),
                      Catch::Contains("clamping_reaction"));
  REQUIRE_THROWS_WITH(safety::load_safety_config(root + "/config/safety.yaml", {"nope=1"}),
                      Catch::Contains("nope"));
  // a typo in a list entry: file, key, expected set and actual value
  const std::string file = root + "/config/safety.yaml";
  std::string msg;
  try {
    safety::load_safety_config(file, {"upstream_services=[bridge, estimtor, detector]"});
  } catch (const config::ConfigError& e) {
    msg = e.what();
  }
  CHECK(msg == file + ": safety config: key 'upstream_services[1]': expected one of bridge, "
                      "estimator, detector, got 'estimtor'");
  REQUIRE_THROWS_WITH(safety::load_safety_config(file, {"upstream_services=[]"}),
                      Catch::StartsWith(file) && Catch::Contains("an empty list"));
  // primary_method moved to the detector config: refused with where it went (issue 17)
  REQUIRE_THROWS_WITH(safety::load_safety_config(file, {"primary_method=direct_ekff"}),
                      Catch::StartsWith(file) && Catch::Contains("'direct_ekff'") &&
                          Catch::Contains("key 'primary_method' was removed") &&
                          Catch::Contains("detector config"));
  // a directory is a config error naming it, not an abort
  REQUIRE_THROWS_WITH(safety::load_safety_config(root + "/config"),
                      Catch::Contains(root + "/config: cannot open file: is a directory"));
}

namespace {
std::int64_t counter(const reflex::status_t& s, const std::string& name) {
  for (int i = 0; i < s.n_counters; ++i)
    if (s.counter_names[i] == name) return s.counter_values[i];
  return -1;
}
}  // namespace

TEST_CASE("safety node: status counters keep their names and order, each the machine's count",
          "[safety][service]") {
  Node n;
  for (int i = 0; i < 5; ++i) n.step();
  n.node->tick(service::mono_us());
  n.node->status().publish();
  drain(n.l);
  REQUIRE_FALSE(n.sink.status.empty());
  const auto& s = n.sink.status.back();
  // memq:// without keys: no auth_* counters; counters appended later may follow these.
  const std::vector<std::string> names = {
      "malformed",       "early_answers_held", "wrenches",        "joints",
      "contacts",        "commands",           "resets_accepted", "resets_refused",
      "trips_stale",     "trips_seq_gap",      "trips_nonfinite", "trips_upstream",
      "timeouts_answered", "reactions",        "out_of_order",    "duplicates",
      "implausible",     "implausible_answers", "second_stream",  "restarts",
      "trips_silence",   "answered_latched",   "unanswered_lost", "trips_sensor",
      "pauses_excused"};
  REQUIRE(s.counter_names.size() >= names.size());
  for (std::size_t i = 0; i < names.size(); ++i) CHECK(s.counter_names[i] == names[i]);
  const auto& c = n.node->machine().counters();
  CHECK(counter(s, "wrenches") == c.wrenches);
  CHECK(counter(s, "joints") == c.joints);
  CHECK(counter(s, "commands") == c.commands);
  CHECK(c.joints == 5);
  CHECK(counter(s, "pauses_excused") == c.pauses_excused);
}

TEST_CASE("safety node: a rejected sensor sample (state flags) stops at once; no contact reaction",
          "[safety][service][faults]") {
  Node n;
  for (int i = 0; i < 20; ++i) n.step();
  n.send_joints();
  // The detector passes the state's flags on in its wrench (the safety reads no REFLEX_STATE);
  // the detector's (pre-issue-19) collision for that sample changes nothing.
  auto w = wrench(n.k, 60.0);
  w.state_flags = core::kFlagNonFinite;
  n.l.publish(service::channel::kWrench, &w);
  drain(n.l);
  // Answered once, by the STOP with the sensor fault.
  REQUIRE(n.sink.cmds.size() == 21);
  REQUIRE(n.sink.cmds.back().answers_seq == n.k);
  REQUIRE(n.sink.cmds.back().mode == +reflex::safety_cmd_t::STOP);
  REQUIRE(n.sink.cmds.back().reason.find("sensor fault") != std::string::npos);
  ++n.k;
  for (int i = 0; i < 5; ++i) n.step(60.0);
  REQUIRE(n.sink.cmds.size() == 26);
  for (const auto& c : n.sink.cmds) {
    REQUIRE(c.mode != +reflex::safety_cmd_t::RETRACT);
    REQUIRE(c.mode != +reflex::safety_cmd_t::RELEASE);
  }
  REQUIRE(n.node->status().state() == +reflex::status_t::FAULT);
}

TEST_CASE("safety node: the detector's messages carry what it needs (primary, flags, velocity)",
          "[safety][service]") {
  Node n;
  for (int i = 0; i < 20; ++i) n.step();
  // A flagged state on REFLEX_STATE is not read here (the wrench carries the flags): no answer.
  const auto j = joints(n.k);
  n.l.publish(service::channel::kJoints, &j);
  reflex::state_t st{};
  st.utime = j.utime;
  st.answers_seq = n.k;
  st.seq = 5000 + n.k;
  st.flags = core::kFlagNonFinite;
  n.l.publish(service::channel::kState, &st);
  drain(n.l);
  REQUIRE(n.sink.cmds.size() == 20);
  // The primary is the entry the wrench names: mo_k135 (index 2) over the limit, the others not.
  auto w = wrench(n.k, 1.0);
  w.primary = 2;
  w.methods[2].wrench[0] = 12.0;
  w.methods[2].exceeded[0] = true;
  n.l.publish(service::channel::kWrench, &w);
  drain(n.l);
  REQUIRE(n.sink.cmds.size() == 21);
  REQUIRE(n.sink.cmds.back().mode == +reflex::safety_cmd_t::RETRACT);
  REQUIRE(n.sink.cmds.back().reason.find("mo_k135") != std::string::npos);
  // The detector's flags decide, the safety does not recompute them: over the number but not
  // flagged (a detector whose threshold is not the one in the entry) is no contact.
  Node m;
  for (int i = 0; i < 20; ++i) m.step();
  const auto j2 = joints(m.k);
  m.l.publish(service::channel::kJoints, &j2);
  auto w2 = wrench(m.k, 1.0);
  w2.methods[0].wrench[0] = 12.0;
  w2.methods[0].exceeded[0] = false;
  m.l.publish(service::channel::kWrench, &w2);
  drain(m.l);
  REQUIRE(m.sink.cmds.back().mode == +reflex::safety_cmd_t::RUN);
  // RELEASE reverses the platform velocity the clamp event carries (contact_t.xd_E).
  ++m.k;
  reflex::contact_t c{};
  c.utime = 1000 * m.k;
  c.answers_seq = m.k;
  c.method = "direct_ekf";
  c.primary = true;
  c.wrench[0] = 12.0;
  c.threshold[0] = c.threshold[1] = 7.5;
  c.threshold[2] = 0.5;
  c.xd_E[1] = 0.2;  // [m/s] approaching along +y
  c.body = "chain1_link2";
  c.contact_class = "clamping";
  const auto j3 = joints(m.k);
  m.l.publish(service::channel::kJoints, &j3);
  m.l.publish(service::channel::kContact, &c);
  const auto w3 = wrench(m.k, 12.0);
  m.l.publish(service::channel::kWrench, &w3);
  drain(m.l);
  REQUIRE(m.sink.cmds.back().mode == +reflex::safety_cmd_t::RELEASE);
  REQUIRE(m.sink.cmds.back().direction[1] == Approx(-1.0));
  REQUIRE(m.sink.cmds.back().direction[0] == Approx(0.0).margin(1e-12));
}

TEST_CASE("safety node: answers ahead of the joints are rejected and named in the status",
          "[safety][service][plausibility]") {
  Node n;
  for (int i = 0; i < 20; ++i) n.step();
  n.send_joints();
  // Three samples ahead, before the real answer: beyond what transport reordering explains (up
  // to SafetyNode::kEarlyAhead = 2 ahead is held for its sample; forged answers are stopped by
  // authentication before they get here).
  const auto rogue = wrench(n.k + 3, 0.0);
  n.l.publish(service::channel::kWrench, &rogue);
  const auto real = wrench(n.k, 30.0);
  n.l.publish(service::channel::kWrench, &real);
  drain(n.l);
  REQUIRE(n.sink.cmds.back().answers_seq == n.k);
  REQUIRE(n.sink.cmds.back().mode == +reflex::safety_cmd_t::RETRACT);  // at once, not 6 ms later
  n.node->tick(service::mono_us());
  n.node->status().publish();
  drain(n.l);
  const auto& s = n.sink.status.back();
  REQUIRE(counter(s, "implausible_answers") == 1);
  REQUIRE(counter(s, "early_answers_held") == 0);
  REQUIRE(s.detail.find("wrench answering seq 23") != std::string::npos);
  REQUIRE(s.detail.find("ahead of the newest joints sample") != std::string::npos);
}

TEST_CASE("safety node (realtime): its own deadline answers a dead pipeline and a silent robot",
          "[safety][service][deadline]") {
  Node n({}, /*lockstep=*/false);
  for (int i = 0; i < 20; ++i) n.step();
  n.send_joints();
  drain(n.l);
  n.node->tick(service::mono_us());
  REQUIRE(n.sink.cmds.size() == 20);
  const std::int64_t deadline = n.node->wake_deadline_us();
  REQUIRE(deadline - service::mono_us() <= 8000);
  REQUIRE(deadline - service::mono_us() > 7000);
  while (service::mono_us() < deadline) {
  }
  n.tick_now();
  n.require_last_stop(21, 20, "wall time");

  // A silent joints stream (everything answered): the STOP answers the overdue sample.
  Node m({}, false);
  for (int i = 0; i < 20; ++i) m.step();
  const std::int64_t t0 = service::mono_us();
  while (service::mono_us() - t0 < 12000) {
  }
  m.tick_now();
  m.require_last_stop(21, 20, "no joints sample for");
}

TEST_CASE("safety node: a wrench that overtakes its joints sample is held, not rejected",
          "[safety][service]") {
  // UDP keeps no order between senders: on a loaded machine the detector's answer to sample k
  // reached the safety before the bridge's sample k, was rejected as "ahead of the newest joints
  // sample", and the sample stayed unanswered until the deadline stopped the robot.
  lcm::LCM l("memq://");
  REQUIRE(l.good());
  core::SafetyConfig cfg;
  safety::SafetyNode node(l, cfg, /*lockstep=*/false);
  Sink sink;
  l.subscribe(service::channel::kSafety, &Sink::on_cmd, &sink);
  for (std::int64_t k = 0; k < 30; ++k) {
    const auto j = joints(k);
    const auto w = wrench(k, 1.0);
    if (k % 3 == 1) {  // the answer first
      l.publish(service::channel::kWrench, &w);
      drain(l);
      l.publish(service::channel::kJoints, &j);
    } else {
      l.publish(service::channel::kJoints, &j);
      drain(l);
      l.publish(service::channel::kWrench, &w);
    }
    drain(l);
  }
  REQUIRE(sink.cmds.size() == 30);
  for (std::int64_t k = 0; k < 30; ++k) {
    CHECK(sink.cmds[static_cast<std::size_t>(k)].answers_seq == k);
    CHECK(sink.cmds[static_cast<std::size_t>(k)].mode == +reflex::safety_cmd_t::RUN);
  }
  CHECK(node.machine().counters().implausible_answers == 0);
  CHECK(!node.machine().latched());
  // Far ahead is still implausible (a rogue's or a broken clock's), never held.
  const auto w = wrench(40, 1.0);
  l.publish(service::channel::kWrench, &w);
  drain(l);
  CHECK(node.machine().counters().implausible_answers == 1);
}
