#include "bridge.h"

#include "reflex/config/robot_yaml.h"
#include "reflex/service/runtime.h"

namespace reflex::bridge {

BridgeOptions options_from_flags(const std::string& scenario_flag, const std::vector<std::string>& sets,
                                 const std::string& robot_flag, const std::string& source_dir) {
  BridgeOptions o;
  o.scenario = load_scenario(service::resolve_path(scenario_flag, source_dir), sets);
  const std::string robot = !robot_flag.empty()        ? robot_flag
                            : !o.scenario.robot.empty() ? o.scenario.robot
                                                        : "config/robots/imes_bench_sim.yaml";
  o.robot = robot::load_true_robot(service::resolve_path(robot, source_dir));  // no imu: there (the scenario's sim.imu)
  return o;
}

robot::LoopOptions loop_options(const BridgeOptions& opt) {
  robot::LoopOptions lo;
  lo.scenario = opt.scenario;
  // The controller models the simulated robot from its physical masses (what the MJCF simulates).
  lo.robot = simulated_model_config(opt.robot);
  lo.lockstep = opt.lockstep;
  lo.max_runtime_s = opt.max_runtime_s;
  lo.program = opt.program;
  return lo;
}

Bridge::Bridge(const BridgeOptions& opt, lcm::LCM& lcm)
    : backend_(std::make_unique<SimBackend>(opt.scenario, opt.robot)),
      loop_(std::make_unique<robot::RobotLoop>(loop_options(opt), *backend_, lcm)) {}

int Bridge::run() { return loop_->run(); }

}  // namespace reflex::bridge
