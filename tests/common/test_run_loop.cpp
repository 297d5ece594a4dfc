// service::run_loop over memq: the tick after handled traffic and on a timeout, the periodic
// status only when idle, the runtime limit and a requested stop.
#include <catch2/catch.hpp>

#include <vector>

#include "reflex/service/run_loop.h"

using namespace reflex::service;

namespace {
struct Counter {
  int n = 0;
  void on(const lcm::ReceiveBuffer*, const std::string&) { ++n; }
};
struct Tick {
  std::int64_t now, woke_late_us, now0;
  int samples, statuses;
};
}  // namespace

TEST_CASE("run_loop: ticks after traffic and on timeout, status when idle, stops at max runtime",
          "[runtime][run_loop]") {
  auto lcm = make_lcm("memq://", "test");
  Counter samples, statuses;
  lcm->subscribe("RUN_LOOP_TEST", &Counter::on, &samples);
  lcm->subscribe(channel::kStatus, &Counter::on, &statuses);
  StatusPublisher st(*lcm, "unit");  // a fresh publisher: its first status is due at once
  const char msg[] = "sample";
  lcm->publish("RUN_LOOP_TEST", msg, sizeof msg);
  lcm->publish("RUN_LOOP_TEST", msg, sizeof msg);

  constexpr std::int64_t kWaitUs = 20000;
  std::vector<Tick> ticks;
  ticks.reserve(64);
  std::int64_t now0 = 0;
  const LoopOptions opt{"test", mono_us(), 0.1};
  const LoopEnd end = run_loop(
      *lcm, st, opt,
      [&](std::int64_t t) {
        now0 = t;
        return kWaitUs;
      },
      [&](std::int64_t now, std::int64_t late) {
        ticks.push_back({now, late, now0, samples.n, statuses.n});
      });

  CHECK(end == LoopEnd::kMaxRuntime);
  REQUIRE(ticks.size() >= 3);
  // One message per poll, each followed by a tick; the wait ended early (woke_late < 0), and a
  // status is not sent on the traffic path.
  CHECK(ticks[0].samples == 1);
  CHECK(ticks[1].samples == 2);
  for (int i = 0; i < 2; ++i) {
    CHECK(ticks[i].woke_late_us < 0);
    CHECK(ticks[i].statuses == 0);
  }
  // Then the poll times out: a tick without a new sample, back no earlier than the hook's wait.
  CHECK(ticks[2].samples == 2);
  CHECK(ticks[2].woke_late_us >= 0);
  for (const Tick& t : ticks)  // the timeout passed to poll is the hook's (nothing due shortens it)
    CHECK(t.woke_late_us == t.now - (t.now0 + kWaitUs));
  // The first idle moment sent the publisher's due status (handled by a later poll).
  while (lcm->handleTimeout(0) > 0) {
  }
  CHECK(statuses.n >= 1);
  CHECK(st.msg().seq >= 1);
  // Returned at the first tick past the limit.
  CHECK(ticks.back().now - opt.start_us > 100000);
  CHECK(ticks[ticks.size() - 2].now - opt.start_us <= 100000);
}

// Declared last: the stop flag is process-wide and stays set (ctest runs each case on its own).
TEST_CASE("run_loop: returns when a stop is requested", "[runtime][run_loop]") {
  auto lcm = make_lcm("memq://", "test");
  StatusPublisher st(*lcm, "unit");
  REQUIRE_FALSE(stop_requested());
  int waits = 0, ticks = 0;
  const LoopEnd end = run_loop(
      *lcm, st, LoopOptions{"test", mono_us(), 0},
      [&](std::int64_t) {
        ++waits;
        return std::int64_t{1000};
      },
      [&](std::int64_t, std::int64_t) {
        if (++ticks == 3) request_stop();
      });
  CHECK(end == LoopEnd::kStopped);
  CHECK(ticks == 3);
  CHECK(waits == 3);
  CHECK(stop_requested());
}
