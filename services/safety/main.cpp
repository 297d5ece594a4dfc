// reflex-safety: latched safety reaction (RUN -> reaction per contact class -> HOLD until an
// operator reset) and fail-safe watchdog; one safety_cmd_t per sample on REFLEX_SAFETY.
#include <unistd.h>

#include <algorithm>
#include <iostream>

#include "reflex/service/cli.h"
#include "reflex/service/run_loop.h"
#include "reflex/status_t.hpp"
#include "safety_node.h"
#include "safety_yaml.h"

namespace {
const char* kProg = "reflex-safety";
}  // namespace

int main(int argc, char** argv) {
  using namespace reflex;
  service::CommonFlags f = service::parse_flags(
      argc, argv, kProg,
      "Safety reaction for the 3-RRR: subscribes REFLEX_JOINTS, REFLEX_WRENCH, REFLEX_CONTACT,\n"
      "REFLEX_STATUS, REFLEX_RESET; publishes one safety_cmd_t per sample on REFLEX_SAFETY\n"
      "(answers_seq = joints seq) and REFLEX_STATUS (service \"safety\"). A primary contact\n"
      "event triggers stop / retract (collision) or release (clamping), then a latched HOLD until\n"
      "a reset_t on REFLEX_RESET (refused while the detector still sees contact). Stale or\n"
      "gapped streams, non-finite values and upstream STALE/FAULT stop and latch.\n"
      "Default --config config/safety.yaml. Config errors exit 2.",
      {{"mode", "lockstep|realtime", "wall-clock watchdog per sample: lockstep (default) uses "
                                     "stale_wall_lockstep_us, realtime stale_wall_realtime_us"},
       service::kConfigReferenceFlag});
  service::maybe_print_config_reference(f, core::fields::reference(core::SafetyConfig{}));
  const std::string mode = service::flag_value(f, "mode", "lockstep");
  if (mode != "lockstep" && mode != "realtime") {
    std::cerr << kProg << ": flag --mode: expected lockstep or realtime, got '" << mode << "'\n";
    return 2;
  }
  const core::SafetyConfig cfg = service::load_or_exit(
      kProg, [&] { return safety::safety_config_from_flags(f.config_path, f.sets, REFLEX_SOURCE_DIR); });
  auto lcm = service::make_lcm(f, kProg, service::Source::kSafety);
  safety::SafetyNode node(*lcm, cfg, mode == "lockstep");
  std::cerr << kProg << ": " << service::channel_filter_note(*lcm) << "\n";
  service::install_signal_handlers();
  const service::LoopOptions loop{kProg, service::mono_us(), f.max_runtime_s};
  node.status().publish();
  // Wait for traffic or the next wall deadline (the oldest pending sample's, the joints stream's
  // silence), whichever is first: no periodic ticks (on the pinned realtime CPU each would preempt
  // the pipeline). 20 ms at most, for the status publication and the --max-runtime check.
  const auto wait_us = [&](std::int64_t now0) {
    return std::max<std::int64_t>(0, std::min<std::int64_t>(node.wake_deadline_us() - now0, 20000));
  };
  // woke_late_us: back later than the wait allowed (however it ended), this process could not
  // run, a host pause (SafetyNode::tick).
  const auto tick = [&](std::int64_t now, std::int64_t woke_late_us) {
    node.tick(now, woke_late_us);
  };
  if (service::run_loop(*lcm, node.status(), loop, wait_us, tick) == service::LoopEnd::kLcmError)
    return cli::kUnavailable;
  // The last status keeps the safety's own state (update_status: STOPPED / FAULT there mean a
  // latched reaction), unlike the other services' STOPPED on exit.
  node.status().publish();
  return 0;
}
