// reflex-bridge: the robot side of the pipeline. --backend sim (default): the simulated IMES 3-RRR
// bench (MuJoCo 2.2); --backend ethercat: the real bench over EtherCAT (EthercatBackend on the SOEM
// master, services/ethercat/backend; realtime only). A build without the SOEM master refuses
// --backend ethercat at start-up, naming what is missing.
#include <unistd.h>

#include <algorithm>
#include <iostream>

#include "bridge.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/config/yaml_reader.h"
#ifdef REFLEX_HAVE_ETHERCAT
#include "ethercat_backend.h"
#include "reflex/ethercat/hardware_config.h"
#endif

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
       {"hardware", "FILE", "--backend ethercat: the bus (default config/hardware/imes_bench.yaml); "
                            "--set hardware.KEY=VALUE overrides its keys, e.g. hardware.bus.interface=eth1"},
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
#ifndef REFLEX_HAVE_ETHERCAT
  if (backend == "ethercat") {
    // This build has no SOEM master: say what is missing rather than run anything.
    std::cerr << prog << ": --backend ethercat: this reflex-bridge was built without the EtherCAT "
                 "master (SOEM; REFLEX_BUILD_ETHERCAT, docs/ethercat.md \"Build\"), so it has no EtherCAT "
                 "backend. Use --backend sim, or rebuild with the master.\n";
    return 2;
  }
#endif
  if (backend == "ethercat" && mode != "realtime") {
    std::cerr << prog << ": --backend ethercat: --mode " << mode << " refused: a real robot cannot wait for "
                 "the pipeline's answers, the bus cycle is the clock; use --mode realtime\n";
    return 2;
  }
  // --set hardware.KEY=VALUE goes to the hardware config, every other --set to the scenario.
  std::vector<std::string> scen_sets, hw_sets;
  for (const auto& s : f.sets) {
    if (s.rfind("hardware.", 0) == 0) {
      if (backend != "ethercat") {
        std::cerr << prog << ": --set " << s << ": hardware keys need --backend ethercat\n";
        return 2;
      }
      hw_sets.push_back(s.substr(9));
    } else {
      scen_sets.push_back(s);
    }
  }
  const std::string hardware = service::flag_value(f, "hardware", "config/hardware/imes_bench.yaml");
  for (const auto& e : f.extra)
    if (e.first.empty()) {
      std::cerr << prog << ": unexpected argument '" << e.second << "' (see --help)\n";
      return 2;
    }
  bridge::BridgeOptions opt;
  opt.lockstep = mode == "lockstep";
  opt.max_runtime_s = f.max_runtime_s;
  try {
    opt.scenario = bridge::load_scenario(resolve(scen), scen_sets);
    std::string robot = !f.robot_path.empty() ? f.robot_path
                        : !opt.scenario.robot.empty() ? opt.scenario.robot
                                                      : "config/robots/imes_bench_sim.yaml";
    opt.robot = reflex::robot::load_true_robot(resolve(robot));  // no imu: there (the scenario's sim.imu)
  } catch (const config::ConfigError& e) {
    std::cerr << prog << ": config error: " << e.what() << "\n";
    return 2;
  }
#ifdef REFLEX_HAVE_ETHERCAT
  if (backend == "ethercat") {
    ethercat::HardwareConfig hw;
    try {
      hw = ethercat::load_hardware(resolve(hardware), hw_sets);
    } catch (const config::ConfigError& e) {
      std::cerr << prog << ": config error: " << e.what() << "\n";
      return 2;
    }
    service::install_signal_handlers();
    auto lcm = service::make_lcm(f, prog, service::Source::kBridge);
    try {
      robot::LoopOptions lo;
      lo.scenario = opt.scenario;
      // The controller's model as the sim backend's: the robot file's physical masses.
      lo.robot = bridge::simulated_model_config(opt.robot);
      lo.lockstep = false;
      lo.max_runtime_s = opt.max_runtime_s;
      lo.program = prog;
      ethercat::EthercatBackend be(hw, lo.robot);
      robot::RobotLoop loop(lo, be, *lcm);
      std::cerr << prog << ": EtherCAT on " << hw.interface << ": " << be.master().found().size()
                << " slaves in OP, drives enabled; " << service::channel_filter_note(*lcm) << "\n";
      return loop.run();
    } catch (const std::exception& e) {
      std::cerr << prog << ": " << e.what() << "\n";
      return 2;
    }
  }
#endif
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
