// bench-bridge: the bridge alone in lockstep with a minimal echo peer over udpm (run it inside
// tools/netns-run): prints the real-time factor (sample time / wall time). Goal >= 20x.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "bridge.h"
#include "closed_loop.h"
#include "cpu_affinity.h"
#include "echo_peer.h"
#include "reflex/config/robot_yaml.h"

namespace {
// In-process cost of one sample (controller + MuJoCo substeps + truth), no LCM.
double sample_cost_us(const std::string& scen, int substeps, const std::string& profile = "ideal",
                      const std::string& integrator = "euler") {
  using namespace reflex;
  const core::RobotConfig robot =
      config::load_robot(std::string(REFLEX_SOURCE_DIR) + "/config/robots/imes_bench_sim.yaml");
  bridge::ScenarioConfig sc =
      bridge::load_scenario(scen, {"sim.profile=" + profile, "sim.integrator=" + integrator,
                                   "sim.substeps=" + std::to_string(substeps),
                                   "sim.eq_timeconst_s=" + std::to_string(2e-3 / substeps),
                                   "sim.friction_timeconst_s=" + std::to_string(2e-3 / substeps)});
  bridge::test::ClosedLoop loop(robot, sc);
  const int n = 3000;
  const auto t0 = reflex::service::mono_us();
  loop.run(n, [](long, const core::TrajectorySample&, const bridge::SampleTruth&) {});
  return static_cast<double>(reflex::service::mono_us() - t0) / n;
}
}  // namespace

int main(int argc, char** argv) {
  const char* url = std::getenv("LCM_DEFAULT_URL");
  if (!url || std::string(url).find("udpm") == std::string::npos || !std::getenv("REFLEX_IN_NETNS")) {
    std::fprintf(stderr, "bench-bridge: run inside tools/netns-run (udpm in a private namespace)\n");
    return 2;
  }
  const std::string scen = argc > 1 ? argv[1] : std::string(REFLEX_SOURCE_DIR) +
                                                    "/config/scenarios/contact_free_rectangle.yaml";
  for (int ss : {2, 4, 10})
    std::printf("in-process sample cost (controller + %d MuJoCo substeps + truth): %.1f us\n", ss,
                sample_cost_us(scen, ss));
  std::printf("in-process sample cost, bench profile (sim.profile=bench, 4 substeps): %.1f us\n",
              sample_cost_us(scen, 4, "bench"));
  std::printf("in-process sample cost, bench profile with RK4 (sim.integrator=rk4, 4 substeps): %.1f us\n",
              sample_cost_us(scen, 4, "bench", "rk4"));
  const double dur = argc > 2 ? std::atof(argv[2]) : 4.0;
  // Placements: the kernel's; bridge + peer on one CPU (how the tools place the real-time pipeline,
  // see tools/reflex_tools/rtprio.py: the lockstep round trip is strictly sequential, so a
  // same-CPU hand-over beats a cross-CPU wake-up); the peer on the first CPU and the bridge
  // on the last (its remaining substeps then overlap the peer's answer). The kernel-side channel
  // filter (channel_filter.h) on and, for comparison, off (REFLEX_LCM_FILTER=0, read by the peer
  // and inherited by the bridge child). Idle polling: /dev/cpu_dma_latency held at 0 (PM QoS, as
  // real-time set-ups and cyclictest do), so idle CPUs poll instead of halting and a wake-up needs
  // no inter-processor interrupt; where it cannot be opened (not root) those configs are skipped.
  enum Placement { kKernel, kOneCpu, kSplit };
  struct Config {
    Placement where;
    bool filter, idle_poll;
    int substeps = 0;  // 0: the scenario's; else sim.substeps (the fidelity/speed trade-off)
    const char* profile = "ideal";  // sim.profile (docs/bench-profile.md)
    const char* integrator = "euler";  // sim.integrator
  };
  const reflex::bench::Affinity cpus;
  const Config configs[] = {{kKernel, true, false}, {kOneCpu, false, false}, {kOneCpu, true, false},
                            {kKernel, true, true},  {kOneCpu, true, true},   {kSplit, true, true},
                            {kOneCpu, true, true, 2},        {kOneCpu, true, true, 0, "bench"},
                            {kOneCpu, true, true, 0, "bench", "rk4"}};
  for (const Config& cfg : configs) {
    if (cfg.where != kKernel && cpus.count() < 2) continue;
    int qos_fd = -1;
    if (cfg.idle_poll) {
      qos_fd = open("/dev/cpu_dma_latency", O_WRONLY);
      const std::int32_t zero = 0;
      if (qos_fd < 0 || write(qos_fd, &zero, sizeof zero) != sizeof zero) {
        std::printf("bench-bridge: idle polling not available (/dev/cpu_dma_latency: %s); skipped\n",
                    std::strerror(errno));
        if (qos_fd >= 0) close(qos_fd);
        continue;
      }
    }
    // the bridge child inherits the placement (split: taskset moves it to the last CPU)
    if (cfg.where == kKernel) cpus.restore();
    else reflex::bench::Affinity::pin(cfg.where == kSplit ? cpus.first() : cpus.last());
    if (cfg.filter) unsetenv("REFLEX_LCM_FILTER");
    else setenv("REFLEX_LCM_FILTER", "0", 1);
    const std::string what =
        std::string(cfg.where == kKernel   ? "kernel placement"
                    : cfg.where == kOneCpu ? "bridge + peer on one CPU"
                                           : "peer and bridge on two CPUs") +
        (cfg.filter ? ", kernel channel filter" : ", no channel filter") +
        (cfg.idle_poll ? ", idle polling" : "") +
        (cfg.substeps ? ", " + std::to_string(cfg.substeps) + " substeps" : "") +
        (std::string(cfg.profile) != "ideal" ? std::string(", ") + cfg.profile + " profile" : "") +
        (std::string(cfg.integrator) != "euler" ? std::string(", ") + cfg.integrator : "");
    std::vector<std::string> cmd = {REFLEX_BRIDGE_EXE, "--scenario", scen, "--set",
                                    "duration_s=" + std::to_string(dur), "--set",
                                    std::string("sim.profile=") + cfg.profile, "--set",
                                    std::string("sim.integrator=") + cfg.integrator};
    if (cfg.substeps)  // with the loop-closure and friction time constants at their floor for that step (2 h)
      cmd.insert(cmd.end(), {"--set", "sim.substeps=" + std::to_string(cfg.substeps), "--set",
                             "sim.eq_timeconst_s=" + std::to_string(2e-3 / cfg.substeps), "--set",
                             "sim.friction_timeconst_s=" + std::to_string(2e-3 / cfg.substeps)});
    if (cfg.where == kSplit)
      cmd.insert(cmd.begin(), {"/usr/bin/taskset", "-c", std::to_string(cpus.last())});
    std::vector<double> rtf, rtf_whole;
    for (int rep = 0; rep < 3; ++rep) {
      reflex::bridge_test::EchoPeer peer("", true);
      auto r = peer.run(cmd);
      if (r.exit_code != 0 || r.answered != static_cast<std::int64_t>(dur * 1000)) {
        std::fprintf(stderr, "bench-bridge: bridge exited %d: %s\n", r.exit_code, r.stderr_text.c_str());
        return 1;
      }
      // Real-time factor of the stepping: sample time over wall time from the first joints
      // sample to the last. The whole run (fork to exit, with the bridge's start-up: MJCF, MuJoCo
      // model, LCM self-test) is printed beside it.
      const double step_rtf = (r.last_seq - r.first_seq) * 1e-3 / (r.last_joints_s - r.first_joints_s);
      std::printf("%s, run %d: %.0f samples, %lld answered: stepping %.1fx real time; whole run "
                  "%.3f s wall incl. start-up -> %.1fx\n",
                  what.c_str(), rep, dur * 1000, static_cast<long long>(r.answered), step_rtf,
                  r.wall_s, dur / r.wall_s);
      rtf.push_back(step_rtf);
      rtf_whole.push_back(dur / r.wall_s);
    }
    if (qos_fd >= 0) close(qos_fd);
    std::sort(rtf.begin(), rtf.end());
    std::sort(rtf_whole.begin(), rtf_whole.end());
    std::printf("bench-bridge: %s: median real-time factor %.1fx stepping, %.1fx whole %.0f s runs "
                "(lockstep, %s, minimal echo peer; goal >= 20x)\n",
                what.c_str(), rtf[1], rtf_whole[1], dur, url);
  }
  unsetenv("REFLEX_LCM_FILTER");
  cpus.restore();
  return 0;
}
