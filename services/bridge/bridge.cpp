#include "bridge.h"

namespace reflex::bridge {

namespace {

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

}  // namespace

Bridge::Bridge(const BridgeOptions& opt, lcm::LCM& lcm)
    : backend_(std::make_unique<SimBackend>(opt.scenario, opt.robot)),
      loop_(std::make_unique<robot::RobotLoop>(loop_options(opt), *backend_, lcm)) {}

int Bridge::run() { return loop_->run(); }

}  // namespace reflex::bridge
