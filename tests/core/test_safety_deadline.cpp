// The safety's own deadline and the plausibility of its inputs (issue 19, findings 4, 5, 6, 7, 9),
// on SafetyMachine with explicit sample and wall times. Realtime budgets: 8 ms of sample time,
// 8 ms of wall time; the robot-side watchdog (bridge) is 10 ms of sample time.
#include <catch2/catch.hpp>

#include <cstring>
#include <limits>
#include <vector>

#include "reflex/core/safety.h"

using namespace reflex::core;

namespace {
const Vec3 kThr(7.5, 7.5, 0.5);

struct Rig {
  SafetyMachine sm;
  std::vector<SafetyCommand> sent;  // everything the service would publish, in order
  std::vector<std::string> reasons;
  std::int64_t k = 0;       // next joints seq (utime 1000 k)
  std::int64_t now = 1000000;  // [us] wall clock
  explicit Rig(const SafetyConfig& c = {}, bool lockstep = false) : sm(c, lockstep) {}

  void drain() {
    SafetyCommand c;
    // Bounded: a machine that is due forever must fail the test, not hang it.
    for (int i = 0; i < 1000 && sm.check_timeout(now, c); ++i) keep(c);
  }
  void keep(const SafetyCommand& c) {
    sent.push_back(c);
    reasons.push_back(c.reason ? *c.reason : "");
  }
  void joints(std::int64_t seq, std::int64_t utime) {
    sm.on_joints(seq, utime, now);
    drain();
  }
  void joints() {
    joints(k, 1000 * k);
    ++k;
  }
  bool wrench(std::int64_t seq, const Vec3& F = Vec3::Zero(), std::int64_t utime = -1) {
    WrenchInput w;
    w.answers_seq = seq;
    w.utime_us = utime < 0 ? 1000 * seq : utime;
    w.has_primary = true;
    w.primary_wrench = F;
    w.primary_threshold = kThr;
    w.primary_exceeded = (F.cwiseAbs() - kThr).maxCoeff() > 0.0;
    SafetyCommand c;
    const bool answered = sm.on_wrench(w, now, c);
    if (answered) keep(c);
    drain();
    return answered;
  }
  // One sample of the working pipeline: joints k, 150 us later its wrench, 1 ms period.
  void sample(const Vec3& F = Vec3::Zero()) {
    joints();
    now += 150;
    wrench(k - 1, F);
    now += 850;
  }
  void run(int n) {
    for (int i = 0; i < n; ++i) sample();
  }
  void tick_to(std::int64_t t) {
    now = t;
    drain();
  }
  int count_mode(SafetyMode m) const {
    int n = 0;
    for (const auto& c : sent) n += c.mode == m;
    return n;
  }
  // Still running, and every one of the `n_sent` commands so far was RUN.
  void require_all_run(std::size_t n_sent) const {
    REQUIRE(sm.state() == SafetyState::kRun);
    REQUIRE(count_mode(SafetyMode::kRun) == static_cast<int>(sent.size()));
    REQUIRE(sent.size() == n_sent);
  }
};
}  // namespace

TEST_CASE("deadline: a dead estimator is stopped by the safety itself, before the 10 ms watchdog",
          "[safety][deadline]") {
  for (bool lockstep : {false, true}) {
    Rig r({}, lockstep);
    r.run(100);  // RUN, last answer: seq 99
    const std::int64_t last = r.k - 1;
    REQUIRE(r.sent.back().mode == SafetyMode::kRun);
    const std::size_t before = r.sent.size();
    // The estimator dies: joints keep coming every ms (lockstep: the bridge's 1 ms per missing
    // answer), no wrench ever again.
    int at = -1;
    for (int i = 0; i < 20 && at < 0; ++i) {
      r.joints();
      if (r.sent.size() > before) at = static_cast<int>(r.k - 1);
      r.now += 1000;
    }
    // Trip at joints last + 9 (9 ms ahead of the newest wrench > 8 ms): the bridge's watchdog
    // would brake at the end of its sample last + 10. Every pending sample is answered at once.
    REQUIRE(at == last + 9);
    REQUIRE(r.sent.size() - before == 9);
    for (std::size_t i = before; i < r.sent.size(); ++i) {
      REQUIRE(r.sent[i].mode == SafetyMode::kStop);
      REQUIRE(r.sent[i].latched);
      REQUIRE(r.sent[i].answers_seq == last + 1 + static_cast<std::int64_t>(i - before));
      REQUIRE(r.reasons[i].find("wrench stream stale") != std::string::npos);
    }
    REQUIRE(r.sm.fault_latched());
    // From now on every joints sample is answered at once, without a wrench.
    r.joints();
    REQUIRE(r.sent.back().answers_seq == r.k - 1);
    REQUIRE(r.sent.back().mode == SafetyMode::kStop);
    REQUIRE(r.sm.counters().answered_latched >= 9);
    // A late wrench for an answered sample is not answered twice.
    REQUIRE(!r.wrench(last + 1));
  }
}

TEST_CASE("deadline: the wall budget runs per pending sample, even while joints keep arriving",
          "[safety][deadline]") {
  // Before issue 19 every joints sample restarted the wall timer: a pending sample whose answer
  // never came was never answered while joint samples kept coming. Here sample time runs at half
  // the wall clock (the sample-time budget alone would take 16 ms of wall time).
  Rig r;
  r.run(50);
  const std::int64_t stuck = r.k;
  const std::int64_t t0 = r.now;
  r.joints(r.k, 1000 * r.k);
  ++r.k;
  const std::size_t before = r.sent.size();
  while (r.sent.size() == before && r.now < t0 + 20000) {
    r.now += 1000;
    r.joints(r.k, 1000 * stuck + 500 * (r.k - stuck));  // 0.5 ms of sample time per sample
    ++r.k;
  }
  REQUIRE(r.sent.size() > before);
  REQUIRE(r.now - t0 == 8000);  // the oldest pending sample's 8 ms
  REQUIRE(r.sent[before].answers_seq == stuck);
  REQUIRE(r.sent[before].mode == SafetyMode::kStop);
  REQUIRE(r.reasons[before].find("no wrench for joints seq " + std::to_string(stuck)) != std::string::npos);
  REQUIRE(r.reasons[before].find("wall time") != std::string::npos);
}

TEST_CASE("deadline: producer pauses shorter than the watchdog do not stop; silence does",
          "[safety][deadline][pause]") {
  SECTION("a 7 ms gap in the joints' arrival (the bridge paused), then a burst") {
    Rig r;
    r.run(100);
    r.tick_to(r.now + 6000);  // the next joints sample comes 7 ms after the previous one
    REQUIRE(r.sm.state() == SafetyState::kRun);
    for (int i = 0; i < 8; ++i) {  // the bridge catches up: 8 samples back to back
      r.joints();
      r.now += 50;
      r.wrench(r.k - 1);
      r.now += 50;
    }
    r.run(20);
    r.require_all_run(128);
  }
  SECTION("a 7 ms late answer (the estimator paused) while the joints keep coming") {
    Rig r;
    r.run(100);
    const std::int64_t first = r.k;
    for (int i = 0; i < 8; ++i) {  // joints first .. first + 7, 1 ms apart, no answer
      r.joints();
      r.now += 1000;
    }
    r.now -= 1000 - 100;  // 7.1 ms after the first of them arrived
    for (std::int64_t s = first; s < r.k; ++s) REQUIRE(r.wrench(s));  // the burst of answers
    r.now += 900;
    r.run(20);
    r.require_all_run(128);
  }
  SECTION("a 12 ms silence of the joints stream stops, answering the overdue sample") {
    Rig r;
    r.run(100);
    const std::int64_t t_last = r.now - 1000;  // arrival of the newest joints sample
    REQUIRE(r.sm.silence_deadline_us() == t_last + 10000);  // the robot-side watchdog's 10 ms
    r.tick_to(t_last + 9999);
    REQUIRE(r.sm.state() == SafetyState::kRun);
    r.tick_to(t_last + 12000);
    REQUIRE(r.sm.fault_latched());
    REQUIRE(r.sent.back().mode == SafetyMode::kStop);
    REQUIRE(r.sent.back().answers_seq == 100);  // the next sample, overdue
    REQUIRE(r.reasons.back().find("no joints sample for 12000 us wall time after seq 99 (budget 10000 us)") !=
            std::string::npos);
    REQUIRE(r.sm.counters().trips_silence == 1);
    r.tick_to(r.now + 50000);
    REQUIRE(r.sent.size() == 101);  // once
  }
  SECTION("silence during a contact latch: one STOP, then no deadline left in the past") {
    // Regression: trip() keeps a contact latch, so the silence deadline stayed in the past and
    // the service's wait loop spun at top priority (starving the bridge on the shared CPU).
    Rig r;
    r.run(50);
    r.sample(Vec3(0, 25, 0));  // a collision: RETRACT, then HOLD (latched, no fault)
    r.run(1100);               // reaction_duration_s 1 s
    REQUIRE(r.sm.state() == SafetyState::kHold);
    REQUIRE(!r.sm.fault_latched());
    const std::size_t before = r.sent.size();
    const std::int64_t t_last = r.now - 1000;
    r.tick_to(t_last + 12000);
    REQUIRE(r.sm.counters().trips_silence == 1);
    REQUIRE(r.sent.size() == before + 1);
    REQUIRE(r.sm.silence_deadline_us() == std::numeric_limits<std::int64_t>::max());
    REQUIRE(r.sm.timeout_deadline_us() == std::numeric_limits<std::int64_t>::max());
    r.tick_to(r.now + 1);
    r.tick_to(r.now + 50000);
    REQUIRE(r.sm.counters().trips_silence == 1);
    REQUIRE(r.sent.size() == before + 1);
    // The stream comes back: its silence is watched again.
    r.sample();
    REQUIRE(r.sm.silence_deadline_us() < std::numeric_limits<std::int64_t>::max());
  }
}

TEST_CASE("deadline: a host pause (this process woke late) is not held against the stages",
          "[safety][deadline][pause]") {
  SECTION("the whole host stops 9 ms with a sample pending: excused, the answer comes after it") {
    Rig r;
    r.run(100);
    const std::int64_t k = r.k;
    r.joints();  // arrives at t0; the host pauses right after, for 9 ms
    const std::int64_t t0 = r.now;
    REQUIRE(r.sm.timeout_deadline_us() == t0 + 8000);
    r.now = t0 + 9000;  // the safety wakes 1 ms after its deadline
    REQUIRE(r.sm.excuse_pause(r.now, 1000));
    REQUIRE(r.sm.timeout_deadline_us() == r.now + SafetyMachine::kPauseGraceUs);
    r.drain();
    REQUIRE(r.sm.state() == SafetyState::kRun);
    r.now += 300;  // the stages run: the answer
    REQUIRE(r.wrench(k));
    REQUIRE(r.sent.back().mode == SafetyMode::kRun);
    r.now += 700;
    r.run(10);
    REQUIRE(r.sm.state() == SafetyState::kRun);
    REQUIRE(r.sm.counters().pauses_excused == 1);
  }
  SECTION("a stage stalled beyond the grace still stops; a pause beyond the watchdog is no excuse") {
    Rig r;
    r.run(100);
    r.joints();
    const std::int64_t t0 = r.now;
    r.now = t0 + 9000;
    REQUIRE(r.sm.excuse_pause(r.now, 1000));
    r.tick_to(r.now + SafetyMachine::kPauseGraceUs);  // nothing came in the grace
    REQUIRE(r.sm.fault_latched());
    REQUIRE(r.sent.back().mode == SafetyMode::kStop);
    Rig q;
    q.run(100);
    q.now += 30000;
    REQUIRE(!q.sm.excuse_pause(q.now, 25000));
    q.drain();
    REQUIRE(q.sm.fault_latched());
    REQUIRE(q.reasons.back().find("no joints sample") != std::string::npos);
  }
}

TEST_CASE("plausibility: junk and duplicated joints samples are counted, not adopted, no fault",
          "[safety][plausibility]") {
  Rig r;
  r.run(50);
  r.joints(1000000000000000000LL, 8000000000000000000LL);  // valid fingerprint, junk values
  r.joints(r.k - 1, 1000 * (r.k - 1));                    // a duplicated datagram
  r.run(50);
  REQUIRE(r.sm.state() == SafetyState::kRun);
  REQUIRE(r.count_mode(SafetyMode::kRun) == 100);
  REQUIRE(r.sm.counters().implausible == 1);
  REQUIRE(r.sm.counters().duplicates == 1);
  REQUIRE(r.sm.counters().trips_seq_gap == 0);
  char buf[600];
  r.sm.describe_rejections(buf, sizeof buf);
  REQUIRE(std::strstr(buf, "1 implausible") != nullptr);
  REQUIRE(std::strstr(buf, "seq 1000000000000000000 utime 8000000000000000000 us") != nullptr);
}

TEST_CASE("plausibility: a rogue wrench one sample ahead does not mask the real ones (finding 4)",
          "[safety][plausibility]") {
  Rig r;
  r.run(50);
  const Vec3 F(0.0, -30.0, 0.0);  // the contact, in the real wrench of the next sample
  r.joints();
  const std::int64_t k = r.k - 1;
  // The rogue answers k + 1 (not seen yet) with a quiet wrench before the real answer to k.
  REQUIRE(!r.wrench(k + 1));
  REQUIRE(r.sm.counters().implausible_answers == 1);
  REQUIRE(r.wrench(k, F));  // the real one: taken, the reaction comes at sample k itself
  REQUIRE(r.sent.back().answers_seq == k);
  REQUIRE(r.sent.back().mode == SafetyMode::kRetract);
  // A wrench whose utime is not its joints sample's is rejected too.
  Rig q;
  q.run(20);
  q.joints();
  REQUIRE(!q.wrench(q.k - 1, Vec3::Zero(), 1000 * (q.k - 1) + 3));
  REQUIRE(q.sm.counters().implausible_answers == 1);
  REQUIRE(q.sm.plausible_answer(q.k - 1, 1000 * (q.k - 1), "state"));
  REQUIRE(!q.sm.plausible_answer(q.k + 5, 1000 * (q.k + 5), "contact"));
  char buf[600];
  q.sm.describe_rejections(buf, sizeof buf);
  REQUIRE(std::strstr(buf, "contact answering seq 26") != nullptr);
  REQUIRE(std::strstr(buf, "ahead of the newest joints sample") != nullptr);
}

TEST_CASE("plausibility: a second interleaved joints stream stops, naming it", "[safety][plausibility]") {
  Rig r;
  r.run(1200);
  for (int i = 0; i < 5 && !r.sm.latched(); ++i) {
    r.joints(3 + i, 1000 * (3 + i));  // a second publisher, another progression
    r.sample();
  }
  REQUIRE(r.sm.fault_latched());
  REQUIRE(r.sm.reason().find("second joints stream: seq 5 utime 5000 us") != std::string::npos);
  REQUIRE(r.sm.counters().second_stream == 1);
  REQUIRE(r.sent.back().mode == SafetyMode::kStop);
}

TEST_CASE("faults are faults: a rejected sensor sample and an unexplained robot stop latch a STOP",
          "[safety][faults]") {
  SECTION("sensor fault (state flags) -> STOP, and the contact that follows changes nothing") {
    Rig r;
    r.run(50);
    r.joints();
    const std::int64_t k = r.k - 1;
    r.sm.on_sensor_fault(k, 1000 * k, "the estimator rejected a non-finite sensor sample");
    r.drain();
    REQUIRE(r.sent.back().answers_seq == k);  // answered at once, no wrench needed
    REQUIRE(r.sent.back().mode == SafetyMode::kStop);
    REQUIRE(r.reasons.back().find("sensor fault") != std::string::npos);
    ContactInput c;
    c.primary = true;
    c.answers_seq = k;
    c.utime_us = 1000 * k;
    c.wrench = Vec3(50, 0, 0);
    c.threshold = kThr;
    r.sm.on_contact(c);
    r.wrench(k, Vec3(50, 0, 0));
    r.run(5);
    REQUIRE(r.count_mode(SafetyMode::kRetract) == 0);
    REQUIRE(r.count_mode(SafetyMode::kRelease) == 0);
  }
  SECTION("the robot side goes from OK to STOPPED while the safety commands RUN") {
    Rig r;
    r.sm.on_status("bridge", kStatusOk, "running");
    r.run(50);
    r.sm.on_status("bridge", kStatusStopped, "watchdog: no valid safety command for 10 ms");
    r.drain();
    REQUIRE(r.sm.fault_latched());
    REQUIRE(r.sm.reason().find("upstream bridge STOPPED while the safety commands RUN: watchdog") !=
            std::string::npos);
    // The braking looks like contact to the estimates: it must never become a motion command.
    r.sample(Vec3(0, 25, 0));
    REQUIRE(r.sent.back().mode == SafetyMode::kStop);
    REQUIRE(r.count_mode(SafetyMode::kRetract) == 0);
  }
  SECTION("STOPPED while following the safety's own reaction is no fault") {
    Rig r;
    r.sm.on_status("bridge", kStatusOk, "running");
    r.run(50);
    r.sample(Vec3(0, 25, 0));
    REQUIRE(r.sent.back().mode == SafetyMode::kRetract);
    r.sm.on_status("bridge", kStatusStopped, "RETRACT by safety");
    r.run(3);
    REQUIRE(r.sent.back().mode == SafetyMode::kRetract);
    REQUIRE(!r.sm.fault_latched());
  }
}
