// The poll loop of the pipeline services (estimator, detector, safety), written once: wait for LCM
// traffic or the service's next wake-up, dispatch, tick, and send a due periodic status when idle.
#pragma once

#include <cstdint>

#include <lcm/lcm-cpp.hpp>

#include "reflex/service/runtime.h"

namespace reflex::service {

struct LoopOptions {
  const char* program = "";     // names the LCM error on stderr
  std::int64_t start_us = 0;    // [us] mono_us() the runtime limit counts from
  double max_runtime_s = 0;     // [s] > 0: return after this much wall time (--max-runtime)
};

enum class LoopEnd {
  kStopped,     // stop_requested() (SIGINT/SIGTERM, request_stop())
  kMaxRuntime,  // LoopOptions::max_runtime_s has passed
  kLcmError,    // poll failed; the error was reported on stderr
};

namespace detail {
void report_lcm_error(const char* program);
}  // namespace detail

// Runs until a stop is requested, the runtime limit passes or LCM fails. Each iteration:
//   now0 = mono_us(); timeout = status.idle_wait_us(wait_us(now0));
//   poll(lcm, timeout)  (dispatches at most one message to the subscriptions' handlers)
//   now = mono_us(); tick(now, now - (now0 + timeout));
//   poll timed out: status.publish_if_due();  then the runtime limit is checked.
// wait_us(now0) -> std::int64_t: [us] the longest the service may wait for traffic.
// tick(now, woke_late_us): called after every poll, whether it timed out or handled a message;
// woke_late_us is how much later than the wait allowed the loop is back (negative when traffic
// ended the wait early; large positive when the process could not run, a host pause).
// The callables are taken by reference and called directly: nothing is allocated per iteration.
// The status before and after the loop (first publication, STOPPED, FAULT) is the caller's.
template <class WaitUs, class Tick>
LoopEnd run_loop(lcm::LCM& lcm, StatusPublisher& status, const LoopOptions& opt, WaitUs&& wait_us,
                 Tick&& tick) {
  while (!stop_requested()) {
    const std::int64_t now0 = mono_us();
    const std::int64_t timeout_us = status.idle_wait_us(wait_us(now0));
    bool got = false;
    if (!poll(lcm, timeout_us, &got)) {
      detail::report_lcm_error(opt.program);
      return LoopEnd::kLcmError;
    }
    const std::int64_t now = mono_us();
    tick(now, now - (now0 + timeout_us));
    if (!got) status.publish_if_due();  // idle: the periodic status goes out now
    if (opt.max_runtime_s > 0 && static_cast<double>(now - opt.start_us) > opt.max_runtime_s * 1e6)
      return LoopEnd::kMaxRuntime;
  }
  return LoopEnd::kStopped;
}

}  // namespace reflex::service
