// reflex-detector: contact detection on REFLEX_STATE (direct method eq. 5, MO bank eq. 3),
// publishing REFLEX_WRENCH / REFLEX_CONTACT / REFLEX_STATUS. Thresholds from contact-free logs
// are derived offline by `reflex-calib thresholds` (services/detector/threshold_logs.h).
#include <unistd.h>

#include <iostream>

#include <lcm/lcm-cpp.hpp>

#include "detector_node.h"
#include "detector_yaml.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/service/cli.h"
#include "reflex/service/run_loop.h"

namespace {

const char* kProg = "reflex-detector";

}  // namespace

int main(int argc, char** argv) {
  using namespace reflex;
  if (argc > 1 && std::string(argv[1]) == "derive-thresholds") {  // before its old flags are refused
    std::cerr << kProg << ": derive-thresholds moved to the offline tools: reflex-calib thresholds "
                 "--log LOG[,LOG..] --config DETECTOR.yaml --out FILE [--factor 2] [--skip-s 0.2] "
                 "(the one derivation, also run by the Python suite and campaign)\n";
    return reflex::cli::kUsage;
  }
  service::CommonFlags f = service::parse_flags(
      argc, argv, kProg,
      "Contact detection for the planar 3-RRR (paper eqs. 3 and 5): subscribes REFLEX_STATE and\n"
      "REFLEX_STATUS; publishes REFLEX_WRENCH (every method, every sample), REFLEX_CONTACT (first\n"
      "exceeding sample per method and contact episode, with isolation and class) and\n"
      "REFLEX_STATUS (service \"detector\"). Config errors exit 2. Thresholds from contact-free\n"
      "logs: `reflex-calib thresholds` (the offline tools).\n"
      "Defaults: --robot config/robots/imes_bench.yaml, --config config/detector.yaml.",
      {service::kConfigReferenceFlag},
      /*sub_commands=*/true);
  service::maybe_print_config_reference(f, core::fields::reference(core::DetectorConfig{}));
  const std::string sub = service::flag_value(f, "");
  if (!sub.empty()) {
    std::cerr << kProg << ": unknown sub-command '" << sub << "' (see --help)\n";
    return 2;
  }

  const core::Model model(
      service::load_or_exit(kProg, [&] { return service::model_robot_from_flag(f.robot_path, REFLEX_SOURCE_DIR); }));
  const core::DetectorConfig cfg = service::load_or_exit(
      kProg, [&] { return detector::detector_config_from_flags(f.config_path, f.sets, REFLEX_SOURCE_DIR); });
  auto lcm = service::make_lcm(f, kProg, service::Source::kDetector);
  detector::DetectorNode node(*lcm, model, cfg);
  std::cerr << kProg << ": " << service::channel_filter_note(*lcm) << "\n";
  service::install_signal_handlers();
  const service::LoopOptions loop{kProg, service::mono_us(), f.max_runtime_s};
  node.status().publish();
  if (service::run_loop(*lcm, node.status(), loop, [](std::int64_t) { return std::int64_t{10000}; },
                        [&](std::int64_t now, std::int64_t) { node.tick(now); }) ==
      service::LoopEnd::kLcmError) {
    node.status().set_state(reflex::status_t::FAULT, "LCM error");
    node.status().publish();
    return cli::kUnavailable;
  }
  node.status().set_state(reflex::status_t::STOPPED, "stopped");
  node.status().publish();
  return 0;
}
