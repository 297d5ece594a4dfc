// Every transition of the safety state machine, the refused reset, latch persistence and the
// fail-safe watchdog (stale streams, seq gaps, NaN, upstream status), one case each.
#include <catch2/catch.hpp>

#include <limits>
#include <optional>

#include <cmath>

#include "reflex/core/detector.h"
#include "reflex/core/safety.h"

using namespace reflex::core;

namespace {
const Vec3 kThr(7.5, 7.5, 0.5);

struct Bench {
  SafetyMachine sm;
  SafetyCommand cmd;
  std::int64_t k = 0;        // next joints seq
  std::int64_t now_us = 0;   // wall clock
  explicit Bench(const SafetyConfig& c = {}, bool lockstep = true) : sm(c, lockstep) {}

  std::optional<ContactInput> queued;  // a contact event for sample k, delivered after joints k
  // One lockstep sample: joints k, a queued contact event, then its wrench.
  SafetyCommand sample(const Vec3& F = Vec3::Zero(), bool finite = true) {
    sm.on_joints(k, 1000 * k, now_us);
    if (queued) {
      sm.on_contact(*queued);
      queued.reset();
    }
    WrenchInput w;
    w.answers_seq = k;
    w.utime_us = 1000 * k;
    w.has_primary = true;
    w.primary_method = "direct_ekf";
    w.primary_wrench = F;
    w.primary_threshold = kThr;
    w.primary_exceeded = (F.cwiseAbs() - kThr).maxCoeff() > 0.0;
    w.all_finite = finite && F.allFinite();
    now_us += 200;
    sm.on_wrench(w, now_us, cmd);
    ++k;
    now_us += 100;
    return cmd;
  }
  void contact(ContactClass cls, const Vec3& F, bool primary = true) {
    ContactInput c;
    c.primary = primary;
    c.answers_seq = k;
    c.utime_us = 1000 * k;
    c.cls = cls;
    c.wrench = F;
    c.threshold = kThr;
    queued = c;  // the detector publishes it after joints k (an answer is never ahead of it)
  }
  void run_ms(int n) {
    for (int i = 0; i < n; ++i) sample();
  }
};
}  // namespace

TEST_CASE("safety: STARTING holds (unlatched) until the first wrench, then RUN", "[safety]") {
  Bench b;
  REQUIRE(b.sm.state() == SafetyState::kStarting);
  b.sm.on_joints(0, 0, 0);
  REQUIRE(!b.sm.check_timeout(100000, b.cmd));
  REQUIRE(b.sm.check_timeout(600000, b.cmd));  // 500 ms lockstep timeout
  REQUIRE(b.cmd.mode == SafetyMode::kHold);
  REQUIRE(!b.cmd.latched);
  REQUIRE(b.cmd.answers_seq == 0);
  REQUIRE(b.sm.state() == SafetyState::kStarting);
  b.k = 1;
  const SafetyCommand c = b.sample();
  REQUIRE(c.mode == SafetyMode::kRun);
  REQUIRE(c.answers_seq == 1);
  REQUIRE(b.sm.state() == SafetyState::kRun);
  REQUIRE(b.sm.counters().commands == 2);
}

TEST_CASE("safety: collision -> RETRACT along the external wrench -> latched HOLD -> reset -> RUN",
          "[safety]") {
  Bench b;
  b.run_ms(10);
  const Vec3 F(-15.0, 0.0, 0.25);
  b.contact(ContactClass::kCollision, F);
  SafetyCommand c = b.sample(F);
  REQUIRE(c.mode == SafetyMode::kRetract);
  REQUIRE(c.latched);
  // direction = (F ./ thr) / |F ./ thr|: away from the obstacle (the environment pushes along F).
  const Vec3 w = F.cwiseQuotient(kThr);
  REQUIRE((c.direction - w.normalized()).norm() < 1e-12);
  REQUIRE(c.distance == Vec3(0.02, 0.02, 0.02));
  REQUIRE(c.reason->find("collision") != std::string::npos);
  REQUIRE(b.sm.state() == SafetyState::kReacting);
  // The reaction command repeats unchanged for reaction_duration_s (1 s) of sample time.
  for (int i = 0; i < 999; ++i) REQUIRE(b.sample().mode == SafetyMode::kRetract);
  c = b.sample();
  REQUIRE(c.mode == SafetyMode::kHold);
  REQUIRE(c.latched);
  // Latch persistence: contact-free samples never release it.
  for (int i = 0; i < 3000; ++i) REQUIRE(b.sample().mode == SafetyMode::kHold);
  REQUIRE(b.sm.state() == SafetyState::kHold);
  REQUIRE(b.sm.on_reset("op", "checked"));
  REQUIRE(b.sm.state() == SafetyState::kRun);
  REQUIRE(b.sample().mode == SafetyMode::kRun);
  REQUIRE(b.sm.counters().resets_accepted == 1);
}

TEST_CASE("safety: collision with reaction stop -> STOP -> HOLD", "[safety]") {
  SafetyConfig cfg;
  cfg.collision_reaction = SafetyMode::kStop;
  cfg.reaction_duration_s = 0.01;
  Bench b(cfg);
  b.run_ms(5);
  b.contact(ContactClass::kCollision, Vec3(20, 0, 0));
  SafetyCommand c = b.sample(Vec3(20, 0, 0));
  REQUIRE(c.mode == SafetyMode::kStop);
  REQUIRE(c.direction.norm() == 0.0);
  REQUIRE(c.distance.norm() == 0.0);
  b.run_ms(10);
  REQUIRE(b.sample().mode == SafetyMode::kHold);
}

TEST_CASE("safety: clamping -> RELEASE with the release distances", "[safety]") {
  Bench b;
  b.run_ms(5);
  const Vec3 F(0.0, 3.0, -1.5);
  b.contact(ContactClass::kClamping, F);
  const SafetyCommand c = b.sample(F);
  REQUIRE(c.mode == SafetyMode::kRelease);
  REQUIRE(c.distance == Vec3(0.03, 0.03, 0.05));
  REQUIRE(c.direction.norm() == Approx(1.0));
  REQUIRE(c.direction[2] < 0.0);
  REQUIRE(c.reason->find("clamping") != std::string::npos);
}

TEST_CASE("safety: RELEASE reverses the approach velocity of the detection sample", "[safety]") {
  Bench b;
  b.run_ms(5);
  ContactInput c;
  c.primary = true;
  c.answers_seq = b.k;
  c.utime_us = 1000 * b.k;
  c.cls = ContactClass::kClamping;
  c.wrench = Vec3(-15.9, -3.7, 1.07);
  c.threshold = kThr;
  c.has_xd = true;
  c.xd_E = Vec3(0.0, 0.2, 0.5);  // [m/s, m/s, rad/s]
  b.queued = c;
  const SafetyCommand cmd = b.sample(c.wrench);
  REQUIRE(cmd.mode == SafetyMode::kRelease);
  const Vec3 v(0.0, 0.2, 0.5 * 0.2);  // rotation weighted by release_length_m
  REQUIRE((cmd.direction + v.normalized()).norm() < 1e-12);
}

TEST_CASE("safety: a non-primary contact is ignored; primary exceeded in the wrench still reacts",
          "[safety]") {
  Bench b;
  b.run_ms(5);
  b.contact(ContactClass::kCollision, Vec3(30, 0, 0), /*primary=*/false);
  REQUIRE(b.sample().mode == SafetyMode::kRun);
  // No event received (e.g. still inside an old detector episode): the wrench alone triggers.
  const SafetyCommand c = b.sample(Vec3(0.0, -9.0, 0.0));
  REQUIRE(c.mode == SafetyMode::kRetract);
  REQUIRE(c.direction[1] == Approx(-1.0));
}

TEST_CASE("safety: a wrench-started reaction takes the class of the late primary event", "[safety]") {
  Bench b;
  b.run_ms(5);
  const Vec3 F(0.0, 9.0, -0.8);
  SafetyCommand c = b.sample(F);  // detection sample: exceeded flag, no event yet
  REQUIRE(c.mode == SafetyMode::kRetract);
  b.sample(F);
  b.contact(ContactClass::kClamping, F);  // the event (5 ms isolation window) says clamping
  c = b.sample(F);
  REQUIRE(c.mode == SafetyMode::kRelease);
  REQUIRE(c.distance == Vec3(0.03, 0.03, 0.05));
  // Only once: a later event does not change it again, and the hold comes 1 s after detection.
  b.contact(ContactClass::kCollision, F);
  REQUIRE(b.sample(F).mode == SafetyMode::kRelease);
  for (int i = 0; i < 995; ++i) b.sample();
  REQUIRE(b.sample().mode == SafetyMode::kRelease);  // 999 ms after the detection
  REQUIRE(b.sample().mode == SafetyMode::kHold);
}

TEST_CASE("safety: reset refused while contact persists, while reacting, when not latched",
          "[safety]") {
  SafetyConfig cfg;
  cfg.reaction_duration_s = 0.005;
  Bench b(cfg);
  b.run_ms(3);
  REQUIRE(!b.sm.on_reset("op", "x"));
  REQUIRE(b.sm.last_reset_result().find("not latched") != std::string::npos);
  const Vec3 F(12.0, 0.0, 0.0);
  b.contact(ContactClass::kCollision, F);
  b.sample(F);
  REQUIRE(!b.sm.on_reset("op", "x"));
  REQUIRE(b.sm.last_reset_result().find("reaction still running") != std::string::npos);
  for (int i = 0; i < 10; ++i) b.sample(F);  // the detector still sees the contact
  REQUIRE(b.sm.state() == SafetyState::kHold);
  REQUIRE(!b.sm.on_reset("alice", "try"));
  REQUIRE(b.sm.last_reset_result().find("still sees contact") != std::string::npos);
  REQUIRE(b.sm.last_reset_result().find("alice") != std::string::npos);
  REQUIRE(b.sm.state() == SafetyState::kHold);
  REQUIRE(b.sample(F).mode == SafetyMode::kHold);
  b.sample();  // contact gone
  REQUIRE(b.sm.on_reset("alice", "cleared"));
  REQUIRE(b.sm.counters().resets_refused == 3);
}

TEST_CASE("safety watchdog: stale wrench stream in sample time stops and latches", "[safety][watchdog]") {
  SafetyConfig cfg;
  cfg.stale_sample_us = 5000;  // the budget this case was written for (default now 8000)
  Bench b(cfg);
  b.run_ms(5);
  // The next joints sample is 6 ms of sample time ahead of the newest wrench (> 5 ms).
  b.sm.on_joints(b.k, 1000 * (b.k + 5), b.now_us);
  REQUIRE(b.sm.state() == SafetyState::kReacting);
  REQUIRE(b.sm.reason().find("stale") != std::string::npos);
  REQUIRE(b.sm.fault_latched());
  REQUIRE(b.sm.counters().trips_stale == 1);
}

TEST_CASE("safety watchdog: a joints sample without its wrench is answered with STOP (wall time)",
          "[safety][watchdog]") {
  SafetyConfig cfg;
  cfg.stale_wall_realtime_us = 5000;  // the budget this case was written for (default now 8000)
  Bench b(cfg, /*lockstep=*/false);  // realtime: 5 ms
  b.run_ms(5);
  REQUIRE(b.sm.timeout_deadline_us() == std::numeric_limits<std::int64_t>::max());  // all answered
  b.sm.on_joints(b.k, 1000 * b.k, b.now_us);
  // The service polls until this deadline instead of ticking: it must be where the trip happens.
  REQUIRE(b.sm.timeout_deadline_us() == b.now_us + 5000);
  REQUIRE(!b.sm.check_timeout(b.now_us + 4999, b.cmd));
  REQUIRE(b.sm.check_timeout(b.now_us + 5000, b.cmd));
  REQUIRE(b.sm.timeout_deadline_us() == std::numeric_limits<std::int64_t>::max());
  REQUIRE(b.cmd.answers_seq == b.k);
  REQUIRE(b.cmd.mode == SafetyMode::kStop);
  REQUIRE(b.cmd.latched);
  REQUIRE(b.cmd.reason->find("no wrench") != std::string::npos);
  REQUIRE(!b.sm.check_timeout(b.now_us + 9000, b.cmd));  // answered once
}

TEST_CASE("safety watchdog: seq gap beyond the limit stops and latches", "[safety][watchdog]") {
  Bench b;  // max_seq_gap 2
  b.run_ms(5);
  b.k += 2;  // two missing: tolerated
  REQUIRE(b.sample().mode == SafetyMode::kRun);
  b.k += 3;  // three missing
  const SafetyCommand c = b.sample();
  REQUIRE(c.mode == SafetyMode::kStop);
  REQUIRE(c.reason->find("seq gap") != std::string::npos);
  REQUIRE(b.sm.counters().trips_seq_gap >= 1);
}

TEST_CASE("safety watchdog: non-finite wrench stops; reset refused until finite", "[safety][watchdog]") {
  SafetyConfig cfg;
  cfg.reaction_duration_s = 0.002;
  Bench b(cfg);
  b.run_ms(5);
  SafetyCommand c = b.sample(Vec3(NAN, 0, 0));
  REQUIRE(c.mode == SafetyMode::kStop);
  REQUIRE(c.latched);
  REQUIRE(c.reason->find("non-finite") != std::string::npos);
  b.sample(Vec3(NAN, 0, 0));
  b.sample(Vec3(NAN, 0, 0));
  REQUIRE(b.sm.state() == SafetyState::kHold);
  REQUIRE(!b.sm.on_reset("op", "x"));
  b.sample();
  REQUIRE(b.sm.on_reset("op", "x"));
}

TEST_CASE("safety watchdog: upstream STALE / FAULT stops; STOPPED does not; reset waits for OK",
          "[safety][watchdog]") {
  SafetyConfig cfg;
  cfg.reaction_duration_s = 0.002;
  Bench b(cfg);
  b.run_ms(5);
  b.sm.on_status("bridge", kStatusStopped, "HOLD by safety");
  b.sm.on_status("logger", kStatusFault, "not ours");
  REQUIRE(b.sample().mode == SafetyMode::kRun);
  b.sm.on_status("estimator", kStatusStale, "no IMU");
  REQUIRE(b.sample().mode == SafetyMode::kStop);
  REQUIRE(b.sm.reason().find("estimator") != std::string::npos);
  b.run_ms(5);
  REQUIRE(!b.sm.on_reset("op", "x"));
  REQUIRE(b.sm.last_reset_result().find("estimator") != std::string::npos);
  b.sm.on_status("estimator", kStatusOk, "");
  REQUIRE(b.sm.on_reset("op", "x"));
  b.sm.on_status("detector", kStatusFault, "bad");
  REQUIRE(b.sample().mode == SafetyMode::kStop);
}

TEST_CASE("safety: a fault during a retraction turns it into STOP", "[safety]") {
  Bench b;
  b.run_ms(5);
  b.contact(ContactClass::kCollision, Vec3(20, 0, 0));
  REQUIRE(b.sample(Vec3(20, 0, 0)).mode == SafetyMode::kRetract);
  const SafetyCommand c = b.sample(Vec3(NAN, 0, 0));
  REQUIRE(c.mode == SafetyMode::kStop);
  REQUIRE(c.reason->find("during RETRACT") != std::string::npos);
}

TEST_CASE("safety config validation names the key", "[safety]") {
  SafetyConfig c;
  c.collision_reaction = SafetyMode::kRelease;  // no collision reaction
  REQUIRE_THROWS_WITH(validate_safety_config(c), Catch::Contains("collision_reaction"));
  c = SafetyConfig{};
  c.retract_distance_m = 1.0;
  REQUIRE_THROWS_WITH(validate_safety_config(c), Catch::Contains("retract_distance_m"));
}

TEST_CASE("safety config: upstream_services and primary_method are checked", "[safety]") {
  // (primary_method is the detector's key now, checked by validate_detector_config; the names a
  // bank can produce are still these)
  SafetyConfig c;
  c.upstream_services = {"bridge", "estimtor", "detector"};
  REQUIRE_THROWS_WITH(validate_safety_config(c),
                      Catch::Contains("key 'upstream_services[1]': expected one of bridge, estimator, "
                                      "detector, got 'estimtor'"));
  c.upstream_services = {};
  REQUIRE_THROWS_WITH(validate_safety_config(c),
                      Catch::Contains("key 'upstream_services': expected a non-empty list"));
  c.upstream_services = {"detector", "detector"};
  REQUIRE_THROWS_WITH(validate_safety_config(c), Catch::Contains("upstream_services[1]"));
  c.upstream_services = {"detector"};
  REQUIRE_NOTHROW(validate_safety_config(c));
  for (const char* bad : {"", "direct_ekff", "mo_k135.0", "mo_kx", "mo_k0", "mo_k1e9"}) {
    DetectorConfig d;
    d.primary_method = bad;
    INFO(bad);
    REQUIRE_FALSE(is_method_name(bad));
    REQUIRE_THROWS_WITH(validate_detector_config(d), Catch::Contains("key 'primary_method'") &&
                                                         Catch::Contains(std::string("got '") + bad + "'"));
  }
  for (const char* ok : {"direct_ekf", "direct_numeric", "mo_k135", "mo_k12.5"}) {
    REQUIRE(is_method_name(ok));
    DetectorConfig d;
    d.primary_method = ok;
    if (std::string(ok) == "mo_k12.5") {
      d.mo_gains_per_s.push_back(12.5);
      d.thresholds["mo_k12.5"] = Vec3(1, 1, 1);
    }
    REQUIRE_NOTHROW(validate_detector_config(d));
  }
}
