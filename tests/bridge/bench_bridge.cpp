// bench-bridge: the bridge alone in lockstep with a minimal echo peer over udpm (run it inside
// tools/netns-run): prints the real-time factor (sample time / wall time). Goal >= 20x.
// With --out DIR it writes every sample's latency it measures (latencies.csv: the in-process
// sample cost and the lockstep cycle seen by the peer) for reflex_tools.latency_cdf.
#include <fcntl.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "bridge.h"
#include "closed_loop.h"
#include "bench_clock.h"
#include "cpu_affinity.h"
#include "echo_peer.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/service/cli.h"

namespace {
using reflex::bench::mono_ns;

// Per-sample latencies of one series (a CDF curve), written as "series,sample,latency_us" rows
// (the series quoted: its name has commas).
struct Series {
  std::string name;
  std::vector<double> us;
};

// In-process cost of one sample (controller + MuJoCo substeps + truth), no LCM. The mean is
// returned; when `per_sample` is given, each sample's wall time (one callback to the next) is
// appended to it.
double sample_cost_us(const std::string& scen, int substeps, const std::string& profile = "ideal",
                      const std::string& integrator = "euler", std::vector<double>* per_sample = nullptr) {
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
  if (per_sample) per_sample->reserve(per_sample->size() + n);
  const std::int64_t t0 = mono_ns();
  std::int64_t last = t0;
  loop.run(n, [&](long, const core::TrajectorySample&, const bridge::SampleTruth&) {
    if (!per_sample) return;
    const std::int64_t now = mono_ns();
    per_sample->push_back(1e-3 * static_cast<double>(now - last));
    last = now;
  });
  return 1e-3 * static_cast<double>(mono_ns() - t0) / n;
}

// latencies.csv in `dir` (made with its parents if missing); false with a message on stderr if
// it cannot be written.
bool write_latencies(const std::string& dir, const std::vector<Series>& all) {
  for (std::size_t i = 1; i <= dir.size(); ++i) {
    if (i < dir.size() && dir[i] != '/') continue;
    const std::string part = dir.substr(0, i);
    if (mkdir(part.c_str(), 0755) != 0 && errno != EEXIST) {
      std::fprintf(stderr, "bench-bridge: --out %s: cannot make %s: %s\n", dir.c_str(), part.c_str(),
                   std::strerror(errno));
      return false;
    }
  }
  const std::string path = dir + "/latencies.csv", tmp = path + ".tmp";
  {
    std::ofstream f(tmp);
    f << "series,sample,latency_us\n";
    for (const Series& s : all)
      for (std::size_t i = 0; i < s.us.size(); ++i) f << '"' << s.name << "\"," << i << ',' << s.us[i] << '\n';
    f.flush();
    if (!f) {
      std::fprintf(stderr, "bench-bridge: %s: cannot write\n", tmp.c_str());
      return false;
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::fprintf(stderr, "bench-bridge: %s: %s\n", path.c_str(), std::strerror(errno));
    return false;
  }
  std::printf("bench-bridge: per-sample latencies in %s (draw: python -m reflex_tools.latency_cdf %s "
              "--out %s/latency_cdf.png)\n", path.c_str(), path.c_str(), dir.c_str());
  return true;
}
}  // namespace

int main(int argc, char** argv) {
  std::string scen = std::string(REFLEX_SOURCE_DIR) + "/config/scenarios/contact_free_rectangle.yaml";
  std::string out_dir;
  double dur = 4.0;
  long long repeats = 3;
  int n_positional = 0;
  reflex::cli::Parser p(
      "bench-bridge",
      "The bridge alone (reflex-bridge: controller, MuJoCo, sensor models) in lockstep with a minimal\n"
      "echo peer over udpm, run inside tools/netns-run. Prints the in-process cost of one sample\n"
      "(no LCM) and, per placement, channel filter, idle polling, substeps and sim profile, the\n"
      "real-time factor (sample time / wall time; goal >= 20x). With --out DIR, every sample's\n"
      "latency goes to DIR/latencies.csv: the in-process sample cost and the lockstep cycle seen by\n"
      "the peer (its answer to sample k published -> sample k+1 received: both LCM hops and what of\n"
      "the bridge's step has not overlapped the round trip; the peer's own answer time is not in it).");
  p.text("scenario", "FILE", "the scenario the bridge runs (default config/scenarios/contact_free_rectangle.yaml)", &scen)
      .number("seconds", "S", "sample time of each lockstep run (default 4)", &dur, 0.1, 3600)
      .integer("repeats", "N", "lockstep runs per configuration; the median is printed (default 3)", &repeats, 1, 99)
      .text("out", "DIR", "write DIR/latencies.csv (series,sample,latency_us; default: not written)", &out_dir)
      .positional("[SCENARIO [SECONDS]]", [&](const std::string& v) {  // the old form, still taken
        if (n_positional == 0) scen = v;
        else if (n_positional == 1) dur = reflex::cli::to_number("seconds", v, 0.1, 3600);
        else throw reflex::cli::UsageError("unexpected argument '" + v + "'");
        ++n_positional;
      })
      .epilog("Example: tools/netns-run build/bin/bench-bridge --seconds 1 --repeats 1 --out /tmp/bb\n"
              "         .venv/bin/python -m reflex_tools.latency_cdf /tmp/bb/latencies.csv --out /tmp/bb/latency_cdf.png");
  p.parse_or_exit(argc, argv);
  const char* url = std::getenv("LCM_DEFAULT_URL");
  if (!url || std::string(url).find("udpm") == std::string::npos || !std::getenv("REFLEX_IN_NETNS")) {
    std::fprintf(stderr, "bench-bridge: run inside tools/netns-run (udpm in a private namespace)\n");
    return 2;
  }
  const bool keep = !out_dir.empty();
  std::vector<Series> series;
  auto cost = [&](const std::string& name, int ss, const char* profile = "ideal", const char* integrator = "euler") {
    if (keep) series.push_back({"in-process sample: " + name, {}});
    return sample_cost_us(scen, ss, profile, integrator, keep ? &series.back().us : nullptr);
  };
  for (int ss : {2, 4, 10})
    std::printf("in-process sample cost (controller + %d MuJoCo substeps + truth): %.1f us\n", ss,
                cost(std::to_string(ss) + " substeps", ss));
  std::printf("in-process sample cost, bench profile (sim.profile=bench, 4 substeps): %.1f us\n",
              cost("bench profile, 4 substeps", 4, "bench"));
  std::printf("in-process sample cost, bench profile with RK4 (sim.integrator=rk4, 4 substeps): %.1f us\n",
              cost("bench profile, rk4, 4 substeps", 4, "bench", "rk4"));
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
    if (keep) {
      series.push_back({"lockstep cycle: " + what, {}});
      series.back().us.reserve(static_cast<std::size_t>(repeats * dur * 1000));
    }
    for (int rep = 0; rep < repeats; ++rep) {
      reflex::bridge_test::EchoPeer peer("", true);
      // The lockstep cycle: the peer's answer to sample k published (`after`) -> sample k+1
      // received (`hook`, before its answer). No entry for the first sample (start-up). The bridge
      // publishes sample k+1 as soon as answer k is in if its substeps of k are done (they run
      // during the round trip), so the cycle can be as short as the two hops.
      std::int64_t answered_ns = -1;
      if (keep) {
        std::vector<double>* cycle = &series.back().us;
        peer.hook = [&answered_ns, cycle](std::int64_t, reflex::safety_cmd_t&) {
          if (answered_ns >= 0) cycle->push_back(1e-3 * static_cast<double>(mono_ns() - answered_ns));
          return true;
        };
        peer.after = [&answered_ns](std::int64_t, lcm::LCM&) { answered_ns = mono_ns(); };
      }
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
                what.c_str(), rtf[rtf.size() / 2], rtf_whole[rtf_whole.size() / 2], dur, url);
  }
  unsetenv("REFLEX_LCM_FILTER");
  cpus.restore();
  if (keep && !write_latencies(out_dir, series)) return 1;
  return 0;
}
