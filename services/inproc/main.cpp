// reflex-inproc: the whole pipeline (bridge + MuJoCo bench, estimator, detector, safety) in one
// process and one thread on LCM memq://, lockstep, recording every message into an LCM log.
#include <fstream>
#include <iostream>

#include "inproc.h"
#include "reflex/config/yaml_reader.h"
#include "reflex/service/cli.h"
#include "reflex/service/runtime.h"

int main(int argc, char** argv) {
  using namespace reflex;
  const std::string prog = "reflex-inproc";
  inproc::Files files;
  bool profile = false;
  std::string stats;
  const service::CommonFlags f = service::parse_flags(
      argc, argv, prog,
      "The pipeline in one process, one thread: the services' own node classes (reflex-bridge,\n"
      "-estimator, -detector, -safety) on one LCM memq:// instance in lockstep (the bridge steps\n"
      "sample k+1 after the safety answered k; every message reaches its subscribers in publish\n"
      "order). No network, no keys, no namespace needed. The same messages as the four processes\n"
      "over udpm in lockstep, apart from wall-clock stamps (docs/design.md, transport \"inproc\").\n"
      "--set goes to the scenario (as reflex-bridge --set); --robot is the robot the estimator and\n"
      "detector assume (as their --robot), --sim-robot the one the bridge simulates (default: the\n"
      "scenario's). --lcm-url and --keys are refused (nothing leaves the process). Exit 0 done,\n"
      "1 lockstep answer timeout or the log not written, 2 config or start-up error.",
      [&](cli::Parser& p) {
        p.text("scenario", "FILE", "scenario YAML (config/scenarios/*.yaml), required (--config: same)",
               &files.scenario)
            .text("sim-robot", "FILE", "the bridge's true robot (default: the scenario's robot)", &files.sim_robot)
            .text("estimator-config", "FILE", "estimator config (default config/estimator.yaml)",
                  &files.estimator_config)
            .text("detector-config", "FILE", "detector config (default config/detector.yaml)", &files.detector_config)
            .text("safety-config", "FILE", "safety config (default config/safety.yaml)", &files.safety_config)
            .list("estimator-set", "KEY=VALUE", "estimator config override (as reflex-estimator --set), repeatable",
                  &files.estimator_sets)
            .list("detector-set", "KEY=VALUE", "detector config override, repeatable", &files.detector_sets)
            .list("safety-set", "KEY=VALUE", "safety config override, repeatable", &files.safety_sets)
            .text("log", "FILE", "record every message into this LCM log (written as FILE.partial, renamed at the end)",
                  &files.log_path)
            .text("stats", "FILE", "write the run's counters as JSON (events, channels, wall time, handler time)",
                  &stats)
            .option("profile", "print the real-time factor and the per-sample cost per channel on stderr", &profile);
      });
  // --config is the generic service-config flag; for the pipeline its config is the scenario.
  if (files.scenario.empty()) files.scenario = f.config_path;
  files.scenario_sets = f.sets;
  files.model_robot = f.robot_path;
  files.max_runtime_s = f.max_runtime_s;
  if (files.scenario.empty()) {
    std::cerr << prog << ": --scenario FILE is required (see --help)\n";
    return 2;
  }
  if (!f.lcm_url.empty() || !f.keys_path.empty()) {
    std::cerr << prog << ": --lcm-url / --keys do not apply: the pipeline talks memq:// inside this process\n";
    return 2;
  }
  inproc::Options opt;
  try {
    opt = service::load_or_exit(prog, [&] { return inproc::load_options(files, REFLEX_SOURCE_DIR); });
  } catch (const std::exception& e) {
    std::cerr << prog << ": " << e.what() << "\n";
    return 2;
  }
  service::install_signal_handlers();  // Ctrl-C ends the run at the next sample; the log is kept
  inproc::Result r;
  try {
    r = inproc::run(opt);
  } catch (const std::exception& e) {
    std::cerr << prog << ": " << e.what() << "\n";
    return 2;
  }
  if (!stats.empty()) {
    const std::string tmp = stats + ".tmp";
    std::ofstream out(tmp);
    out << inproc::stats_json(r, files.log_path);
    out.close();
    if (!out || std::rename(tmp.c_str(), stats.c_str()) != 0) {
      std::cerr << prog << ": cannot write " << stats << "\n";
      return 1;
    }
  }
  if (profile) {
    std::fprintf(stderr, "%s: %lld samples in %.3f s wall (%.3f s CPU): real-time factor %.1f\n",
                 prog.c_str(), static_cast<long long>(r.samples), r.wall_s, r.cpu_s, r.realtime_factor());
    std::fprintf(stderr, "  %-16s %9s %14s\n", "channel", "messages", "us per sample");
    for (const auto& c : r.channels)
      std::fprintf(stderr, "  %-16s %9lld %14.2f\n", c.channel.c_str(), static_cast<long long>(c.messages),
                   r.per_sample_us(c));
    std::fprintf(stderr, "  %-16s %9s %14.2f\n", "(bridge's own)", "", r.bridge_own_us());
  }
  if (!r.log_error.empty()) {
    std::cerr << prog << ": log not written: " << r.log_error << "\n";
    return 1;
  }
  if (!files.log_path.empty())
    std::cerr << prog << ": " << r.events << " events (" << r.log_bytes << " bytes) in " << files.log_path << "\n";
  return r.exit_code;
}
