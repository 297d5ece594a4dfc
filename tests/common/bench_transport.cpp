// bench-transport: the floor LCM udpm sets on this machine, without any reflex code in the loop
// (run it inside tools/netns-run). A ring of N processes passes one message per hop: process 0
// publishes BT_0 for round k, process i answers BT_(i-1) with BT_i, process 0 times the arrival
// of BT_(N-1). N = 2 is a bare round trip, N = 4 the hop count of the pipeline (bridge ->
// estimator -> detector -> safety -> bridge). Optional extra messages per round from process 0
// mimic the bridge (IMU and truth beside the joints). Two pacings: back to back (lockstep, the
// real-time-factor ceiling) and 1 kHz (realtime, the latency floor), each with the kernel's
// placement and with the ring on one CPU (SCHED_FIFO rising along the ring where permitted, as
// tools/reflex_tools/rtprio.py runs the pipeline). Prints p50 / p99 / max of the round trip.
#include <lcm/lcm-cpp.hpp>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "bench_clock.h"
#include "cpu_affinity.h"
#include "reflex/service/cli.h"

namespace {

using reflex::bench::mono_ns;

struct Placement {
  bool one_cpu = false;
  int cpu = -1;
  int fifo_base = 0;  // 0: normal scheduling
};

void place(const Placement& p, int stage) {
  if (p.one_cpu) reflex::bench::Affinity::pin(p.cpu);
  if (p.fifo_base > 0) {
    sched_param sp{};
    sp.sched_priority = p.fifo_base + stage;
    sched_setscheduler(0, SCHED_FIFO, &sp);  // threads LCM starts later inherit it
  }
}

// Stage i > 0: answer BT_(i-1) with BT_i (same payload) until BT_STOP. Announces itself on
// BT_READY every 10 ms until its first input arrives (the parent may subscribe after it starts).
[[noreturn]] void stage_main(int i, const Placement& p) {
  place(p, i);
  lcm::LCM lc;
  if (!lc.good()) _exit(3);
  struct H {
    lcm::LCM* lc;
    std::string out;
    bool started = false, stop = false;
    void on(const lcm::ReceiveBuffer* rb, const std::string&) {
      started = true;
      lc->publish(out, rb->data, rb->data_size);
    }
    void on_stop(const lcm::ReceiveBuffer*, const std::string&) { stop = true; }
  } h{&lc, "BT_" + std::to_string(i)};
  lc.subscribe("BT_" + std::to_string(i - 1), &H::on, &h);
  lc.subscribe("BT_STOP", &H::on_stop, &h);
  while (!h.stop) {
    if (!h.started) lc.publish("BT_READY", &i, sizeof i);
    lc.handleTimeout(h.started ? 100 : 10);
  }
  _exit(0);
}

struct Result {
  std::vector<double> rtt_us;
};

double pct(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

// Runs one configuration; returns the round trips (us).
bool run(int n_stages, int extra_msgs, bool paced, int rounds, const Placement& p, Result& r) {
  std::vector<pid_t> kids;
  for (int i = 1; i < n_stages; ++i) {
    const pid_t pid = fork();
    if (pid == 0) stage_main(i, p);
    kids.push_back(pid);
  }
  place(p, 0);
  lcm::LCM lc;
  if (!lc.good()) return false;
  std::uint32_t ready = 0;  // bit i: stage i announced itself
  std::int64_t got = -1;
  struct H {
    std::uint32_t* ready;
    std::int64_t* got;
    void on_ready(const lcm::ReceiveBuffer* rb, const std::string&) {
      int i = 0;
      if (rb->data_size >= sizeof i) std::memcpy(&i, rb->data, sizeof i);
      if (i > 0 && i < 32) *ready |= 1u << i;
    }
    void on_back(const lcm::ReceiveBuffer* rb, const std::string&) {
      if (rb->data_size >= 8) std::memcpy(got, rb->data, 8);
    }
  } h{&ready, &got};
  lc.subscribe("BT_READY", &H::on_ready, &h);
  lc.subscribe("BT_" + std::to_string(n_stages - 1), &H::on_back, &h);
  const std::int64_t t_ready = mono_ns();
  const std::uint32_t all_ready = ((1u << n_stages) - 1u) & ~1u;
  while (ready != all_ready && mono_ns() - t_ready < 5000000000LL) lc.handleTimeout(50);
  bool ok = ready == all_ready;
  // payloads sized like joints_t (104 B), imu_t (80 B), truth_t (194 B)
  std::vector<std::uint8_t> joints(104, 0), imu(80, 0), truth(194, 0);
  pollfd pfd{lc.getFileno(), POLLIN, 0};
  std::int64_t next = mono_ns();
  for (std::int64_t k = 0; ok && k < rounds; ++k) {
    if (paced) {
      next += 1000000;
      const timespec ts{static_cast<time_t>(next / 1000000000), static_cast<long>(next % 1000000000)};
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    }
    std::memcpy(joints.data(), &k, 8);
    if (extra_msgs > 0) lc.publish("BT_IMU", imu.data(), static_cast<unsigned>(imu.size()));
    const std::int64_t t0 = mono_ns();
    lc.publish("BT_0", joints.data(), static_cast<unsigned>(joints.size()));
    if (extra_msgs > 1) lc.publish("BT_TRUTH", truth.data(), static_cast<unsigned>(truth.size()));
    while (got != k) {
      if (::poll(&pfd, 1, 1000) <= 0) break;
      lc.handle();
    }
    if (got != k) break;
    r.rtt_us.push_back(static_cast<double>(mono_ns() - t0) * 1e-3);
  }
  int one = 1;
  lc.publish("BT_STOP", &one, sizeof one);
  for (pid_t pid : kids) {
    int st = 0;
    for (int w = 0; w < 50 && waitpid(pid, &st, WNOHANG) == 0; ++w) usleep(20000);
    if (waitpid(pid, &st, WNOHANG) == 0) {
      kill(pid, SIGKILL);
      waitpid(pid, &st, 0);
    }
  }
  return ok && static_cast<int>(r.rtt_us.size()) == rounds;
}

bool fifo_permitted() {
  sched_param sp{};
  sp.sched_priority = 1;
  if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) return false;
  sp.sched_priority = 0;
  sched_setscheduler(0, SCHED_OTHER, &sp);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  long long rounds_fast = 20000, rounds_paced = 10000;
  int n_positional = 0;
  reflex::cli::Parser p(
      "bench-transport",
      "The floor LCM udpm sets on this machine, no reflex code in the loop (run it inside\n"
      "tools/netns-run): a ring of 2 or 4 processes passes one message per hop (2: a bare round trip,\n"
      "4: the pipeline's hops), with and without extra messages per round as the bridge sends them,\n"
      "back to back (lockstep: the real-time-factor ceiling) and at 1 kHz (realtime: the latency\n"
      "floor), with the kernel's placement and on one CPU. Prints p50 / p99 / max of the round trip.");
  p.integer("rounds-lockstep", "N", "rounds of each back-to-back case (default 20000)", &rounds_fast, 1, 100000000)
      .integer("rounds-paced", "N", "rounds of each 1 kHz case (default 10000)", &rounds_paced, 1, 100000000)
      .positional("[LOCKSTEP_ROUNDS [PACED_ROUNDS]]", [&](const std::string& v) {  // the old form
        if (n_positional == 0) rounds_fast = reflex::cli::to_integer("rounds-lockstep", v, 1, 100000000);
        else if (n_positional == 1) rounds_paced = reflex::cli::to_integer("rounds-paced", v, 1, 100000000);
        else throw reflex::cli::UsageError("unexpected argument '" + v + "'");
        ++n_positional;
      });
  p.parse_or_exit(argc, argv);
  const char* url = std::getenv("LCM_DEFAULT_URL");
  if (!url || !std::getenv("REFLEX_IN_NETNS")) {
    std::fprintf(stderr, "bench-transport: run inside tools/netns-run (udpm in a private namespace)\n");
    return 2;
  }
  const reflex::bench::Affinity cpus;
  const bool fifo = fifo_permitted();
  std::printf("bench-transport: %s, %d CPUs, SCHED_FIFO %s\n", url, cpus.count(),
              fifo ? "permitted" : "not permitted");
  struct Case {
    const char* what;
    int stages, extra;
  } cases[] = {{"round trip, 1 msg each way (2 processes)", 2, 0},
               {"bridge-like: 3 msgs out, 1 back (2 processes)", 2, 2},
               {"pipeline ring, 4 hops (4 processes)", 4, 0},
               {"pipeline-like: 3 msgs out, 4 hops (4 processes)", 4, 2}};
  for (const Case& c : cases)
    for (int paced = 0; paced < 2; ++paced)
      for (int one = 0; one < 2; ++one) {
        if (one && cpus.count() < 2) continue;
        Placement p;
        p.one_cpu = one != 0;
        p.cpu = cpus.last();
        p.fifo_base = (paced && fifo) ? 20 : 0;  // realtime pacing as the tools run it
        Result r;
        const int rounds = static_cast<int>(paced ? rounds_paced : rounds_fast);
        const bool ok = run(c.stages, c.extra, paced != 0, rounds, p, r);
        cpus.restore();
        sched_param sp{};
        sched_setscheduler(0, SCHED_OTHER, &sp);
        if (!ok) {
          std::printf("  %-50s %-9s %-14s: FAILED after %zu rounds\n", c.what,
                      paced ? "1 kHz" : "lockstep", one ? "one CPU" : "kernel", r.rtt_us.size());
          continue;
        }
        const double p50 = pct(r.rtt_us, 0.5), p99 = pct(r.rtt_us, 0.99),
                     mx = *std::max_element(r.rtt_us.begin(), r.rtt_us.end());
        std::printf("  %-50s %-9s %-24s: p50 %6.0f  p99 %6.0f  max %7.0f us", c.what,
                    paced ? "1 kHz" : "lockstep",
                    one ? (p.fifo_base ? "one CPU, FIFO ladder" : "one CPU") : "kernel placement",
                    p50, p99, mx);
        double mean = 0.0;
        for (double v : r.rtt_us) mean += v / static_cast<double>(r.rtt_us.size());
        if (!paced) std::printf("  mean %5.0f -> at most %.1fx real time with a free simulator", mean, 1000.0 / mean);
        std::printf("\n");
      }
  return 0;
}
