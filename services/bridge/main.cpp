// reflex-bridge: the robot side of the pipeline. --backend sim (default): the simulated IMES 3-RRR
// bench (MuJoCo 2.2); --backend ethercat: the real bench (not part of this build yet: a clear
// start-up error naming what is missing).
#include <unistd.h>

#include <iostream>

#include "bridge.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/config/yaml_reader.h"

namespace {

// Paths relative to the repository root are allowed (scenario files name robot files so).
std::string resolve(const std::string& p) {
  return reflex::service::resolve_path(p, REFLEX_SOURCE_DIR);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace reflex;
  const std::string prog = "reflex-bridge";
  service::CommonFlags f = service::parse_flags(
      argc, argv, prog,
      "The robot side of the pipeline: publishes REFLEX_IMU, REFLEX_JOINTS, REFLEX_STATUS (and, simulated,\n"
      "REFLEX_TRUTH) per sample (the scenario's sample_period_s, default 1 ms) and follows REFLEX_SAFETY.\n"
      "Ends after the scenario's duration_s of sample time (exit 0); a lockstep answer timeout exits 1;\n"
      "config errors and a backend that cannot start exit 2.",
      {{"scenario", "FILE", "scenario YAML (config/scenarios/*.yaml), required (--config: same)"},
       {"mode", "lockstep|realtime", "lockstep (default): step after each answer; realtime: one sample per period"},
       {"backend", "sim|ethercat", "sim (default): the MuJoCo bench; ethercat: the real bench (docs/hardware.md)"},
       service::kConfigReferenceFlag});
  {
    robot::ScenarioConfig defaults;
    core::fields::ReferenceWriter w;
    robot::detail::visit_scenario(w, defaults);
    service::maybe_print_config_reference(f, w.str());
  }
  // --config is the generic service-config flag; for the bridge its config is the scenario.
  const std::string scen = service::flag_value(f, "scenario", f.config_path);
  const std::string mode = service::flag_value(f, "mode", "lockstep");
  const std::string backend = service::flag_value(f, "backend", "sim");
  if (scen.empty()) {
    std::cerr << prog << ": --scenario FILE is required (see --help)\n";
    return 2;
  }
  if (mode != "lockstep" && mode != "realtime") {
    std::cerr << prog << ": --mode: expected lockstep or realtime, got '" << mode << "'\n";
    return 2;
  }
  if (backend != "sim" && backend != "ethercat") {
    std::cerr << prog << ": --backend: expected sim or ethercat, got '" << backend << "'\n";
    return 2;
  }
  if (backend == "ethercat") {
    // No EtherCAT backend exists in this build: say what is missing rather than run anything.
    std::cerr << prog << ": --backend ethercat: this reflex-bridge has no EtherCAT backend: the "
                 "EtherCAT master and the drive/IMU process data (a robot::Backend, services/robot/"
                 "backend.h; contract in docs/hardware.md) are not built in. Use --backend sim, or a "
                 "build with the EtherCAT backend.\n";
    return 2;
  }
  for (const auto& e : f.extra)
    if (e.first.empty()) {
      std::cerr << prog << ": unexpected argument '" << e.second << "' (see --help)\n";
      return 2;
    }
  bridge::BridgeOptions opt;
  opt.lockstep = mode == "lockstep";
  opt.max_runtime_s = f.max_runtime_s;
  try {
    opt.scenario = bridge::load_scenario(resolve(scen), f.sets);
    std::string robot = !f.robot_path.empty() ? f.robot_path
                        : !opt.scenario.robot.empty() ? opt.scenario.robot
                                                      : "config/robots/imes_bench_sim.yaml";
    opt.robot = config::load_robot(resolve(robot));
  } catch (const config::ConfigError& e) {
    std::cerr << prog << ": config error: " << e.what() << "\n";
    return 2;
  }
  service::install_signal_handlers();
  auto lcm = service::make_lcm(f, prog, service::Source::kBridge);
  try {
    bridge::Bridge b(opt, *lcm);
    std::cerr << prog << ": " << service::channel_filter_note(*lcm) << "\n";
    return b.run();
  } catch (const std::exception& e) {
    std::cerr << prog << ": " << e.what() << "\n";
    return 2;
  }
}
