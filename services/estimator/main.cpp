// reflex-estimator: EKF fusion of the platform IMU with the encoders (paper III-B) and the
// numerical baseline; REFLEX_JOINTS + REFLEX_IMU in, REFLEX_STATE + REFLEX_STATUS out.
#include <unistd.h>

#include <iostream>

#include "estimator_node.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/service/cli.h"
#include "reflex/service/run_loop.h"

namespace {
const char* kProg = "reflex-estimator";
}  // namespace

int main(int argc, char** argv) {
  using namespace reflex;
  const service::CommonFlags f = service::parse_flags(
      argc, argv, kProg,
      "Platform state estimator: forward/differential kinematics for pose and velocity, an EKF\n"
      "fusing one platform IMU with the encoders for the acceleration (paper Sec. III-B), and\n"
      "the numerical baseline (double differentiation + causal 20 Hz low-pass). Subscribes\n"
      "REFLEX_JOINTS, REFLEX_IMU; publishes REFLEX_STATE for every joint sample, REFLEX_STATUS.\n"
      "Defaults: --robot config/robots/imes_bench.yaml (IMU mounting from its imu.* keys),\n"
      "--config config/estimator.yaml (IMU bias states; config/estimator_paper.yaml is the\n"
      "paper's filter). Example: --set pairing.imu_delay_ms=3",
      {service::kConfigReferenceFlag});
  service::maybe_print_config_reference(f, core::fields::reference(estimator::ServiceConfig{}));
  const core::RobotConfig robot =
      service::load_or_exit(kProg, [&] { return service::model_robot_from_flag(f.robot_path, REFLEX_SOURCE_DIR); });
  const estimator::ServiceConfig cfg = service::load_or_exit(kProg, [&] {
    return estimator::estimator_config_from_flags(f.config_path, f.sets, REFLEX_SOURCE_DIR);
  });
  auto lcm = service::make_lcm(f, kProg, service::Source::kEstimator);
  service::install_signal_handlers();
  estimator::EstimatorNode node(*lcm, robot, cfg);
  std::cerr << kProg << ": " << service::channel_filter_note(*lcm) << "\n";
  const service::LoopOptions loop{kProg, service::mono_us(), f.max_runtime_s};
  if (service::run_loop(*lcm, node.status(), loop, [](std::int64_t) { return std::int64_t{5000}; },
                        [&](std::int64_t now, std::int64_t) { node.tick(now); }) ==
      service::LoopEnd::kLcmError)
    return cli::kUnavailable;
  node.status().set_state(status_t::STOPPED, "stopped");
  node.status().publish();
  return 0;
}
