// bench-safety: median time of one safety step (wrench sample in, command out) in RUN, with the
// joints sample it answers and the watchdog check. Goal <= 1 us.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "reflex/core/safety.h"
#include "reflex/service/cli.h"

int main(int argc, char** argv) {
  reflex::cli::Parser("bench-safety",
                      "One safety step in RUN (the joints sample, the wrench sample it answers, the watchdog check),\n"
                      "200000 samples, no LCM. Prints median / p99 in us (goal: median <= 1 us); exits 1 if a\n"
                      "sample is not answered RUN.")
      .parse_or_exit(argc, argv);
  using namespace reflex::core;
  SafetyMachine sm(SafetyConfig{}, true);
  WrenchInput w;
  w.has_primary = true;
  w.primary_threshold = Vec3(7.5, 7.5, 0.5);
  SafetyCommand cmd;
  const int n = 200000;
  std::vector<double> us(n);
  int run = 0;
  for (int k = 0; k < n; ++k) {
    w.answers_seq = k;
    w.utime_us = 1000LL * k;
    w.primary_wrench = Vec3(1.0 + 1e-6 * k, -2.0, 0.1);
    const auto t0 = std::chrono::steady_clock::now();
    sm.on_joints(k, w.utime_us, w.utime_us);
    sm.on_wrench(w, w.utime_us + 300, cmd);
    sm.check_timeout(w.utime_us + 400, cmd);
    const auto t1 = std::chrono::steady_clock::now();
    us[k] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    run += cmd.mode == SafetyMode::kRun;
  }
  std::sort(us.begin(), us.end());
  std::printf("bench-safety: %d samples (%d answered RUN)\n", n, run);
  std::printf("safety step (joints + wrench + watchdog): median %.3f us, p99 %.3f us (goal <= 1 us)\n",
              us[n / 2], us[n * 99 / 100]);
  return run == n ? 0 : 1;
}
