// bench-ethercat: the master's 1 kHz cycle over veth against reflex-ethercat-emu, in a private
// network namespace this program makes. Measures per cycle the exchange time (frame out and
// back through the emulator) and the wake-up lateness against the absolute 1 ms schedule, and
// prints p50/p99/max of both and of the period. Not a test: the figures depend on the machine's
// load (docs/ethercat.md records what was measured and under what load).
//   bench-ethercat [--seconds S] [--fifo PRIO] [--cpu N]
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "bus_fixture.h"
#include "master.h"
#include "reflex/service/cli.h"

using namespace reflex::ethercat;

namespace {
double ns(const timespec& t) { return t.tv_sec * 1e9 + t.tv_nsec; }
void report(const char* what, std::vector<double> v) {
  std::sort(v.begin(), v.end());
  auto q = [&](double p) { return v[std::min(v.size() - 1, static_cast<size_t>(p * v.size()))]; };
  std::printf("%-22s p50 %8.1f us   p99 %8.1f us   max %8.1f us\n", what, q(0.5) / 1e3, q(0.99) / 1e3, v.back() / 1e3);
}
}  // namespace

int main(int argc, char** argv) {
  double seconds = 10;
  long long fifo = 0, cpu = -1;
  reflex::cli::Parser p("bench-ethercat",
                        "The master's 1 kHz cycle over veth against reflex-ethercat-emu in a private network\n"
                        "namespace: p50/p99/max of the exchange time, the wake-up lateness and the period.");
  p.number("seconds", "S", "how long to cycle (default 10)", &seconds, 0.01, 86400)
      .integer("fifo", "PRIO", "SCHED_FIFO priority (default 0: the normal scheduler)", &fifo, 0, 99)
      .integer("cpu", "N", "pin to CPU N (default: none)", &cpu, -1, 4095);
  p.parse_or_exit(argc, argv);
  const std::string why = testing::make_bus_namespace();
  if (!why.empty()) { std::fprintf(stderr, "bench-ethercat: cannot make the namespace: %s\n", why.c_str()); return 3; }
  const std::string cfg_path = std::string(REFLEX_SOURCE_DIR) + "/config/hardware/imes_bench.yaml";
  // Placement and priority before the emulator starts: it inherits them.
  if (cpu >= 0) {
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(static_cast<int>(cpu), &one);
    sched_setaffinity(0, sizeof one, &one);
  }
  if (fifo > 0) {
    sched_param sp{};
    sp.sched_priority = static_cast<int>(fifo);
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) std::perror("bench-ethercat: SCHED_FIFO (continuing without)");
  }
  testing::EmulatorProcess emu(std::string(REFLEX_BIN_DIR) + "/reflex-ethercat-emu", cfg_path, {});
  Master m(load_hardware(cfg_path));
  m.start("ecm0");
  m.request(DriveRequest::Enable);
  const long period = static_cast<long>(m.config().cycle_time_s * 1e9);
  const long n = static_cast<long>(seconds / m.config().cycle_time_s);
  std::vector<double> exchange, late, periods;
  exchange.reserve(n); late.reserve(n); periods.reserve(n);
  long bad = 0;
  timespec next, now, after, prev{};
  clock_gettime(CLOCK_MONOTONIC, &next);
  for (long k = 0; k < n; ++k) {
    next.tv_nsec += period;
    while (next.tv_nsec >= 1000000000L) { next.tv_nsec -= 1000000000L; ++next.tv_sec; }
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
    clock_gettime(CLOCK_MONOTONIC, &now);
    const JointSample s = m.cycle({0.1, 0.1, 0.1});
    clock_gettime(CLOCK_MONOTONIC, &after);
    if (!s.ok) ++bad;
    exchange.push_back(ns(after) - ns(now));
    late.push_back(ns(now) - ns(next));
    if (k > 0) periods.push_back(ns(now) - ns(prev));
    prev = now;
  }
  m.stop();
  std::printf("bench-ethercat: %ld cycles at %.3f ms over veth (SOEM master <-> reflex-ethercat-emu), %s\n", n,
              period / 1e6, fifo > 0 ? "SCHED_FIFO" : "SCHED_OTHER");
  report("exchange (out+back)", exchange);
  report("wake-up lateness", late);
  report("cycle period", periods);
  long over = std::count_if(periods.begin(), periods.end(), [&](double p) { return p > 1.5 * period; });
  std::printf("periods > 1.5 ms: %ld   cycles without the expected wkc: %ld\n", over, bad);
  return 0;
}
