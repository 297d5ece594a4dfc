// reflex-safety: latched safety reaction (RUN -> reaction per contact class -> HOLD until an
// operator reset) and fail-safe watchdog; one safety_cmd_t per sample on REFLEX_SAFETY.
#include <unistd.h>

#include <algorithm>
#include <iostream>

#include "reflex/status_t.hpp"
#include "safety_node.h"
#include "safety_yaml.h"

namespace {
const char* kProg = "reflex-safety";
// `p`, or `fallback` when no path was given; relative paths may be below the repository root.
std::string resolve(const std::string& p, const char* fallback) {
  return reflex::service::resolve_path(p.empty() ? std::string(fallback) : p, REFLEX_SOURCE_DIR);
}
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
                                     "stale_wall_lockstep_us, realtime stale_wall_realtime_us"}});
  const std::string mode = service::flag_value(f, "mode", "lockstep");
  if (mode != "lockstep" && mode != "realtime") {
    std::cerr << kProg << ": flag --mode: expected lockstep or realtime, got '" << mode << "'\n";
    return 2;
  }
  if (!service::flag_value(f, "").empty()) {
    std::cerr << kProg << ": unexpected argument '" << service::flag_value(f, "") << "'\n";
    return 2;
  }
  core::SafetyConfig cfg;
  try {
    cfg = safety::load_safety_config(resolve(f.config_path, "config/safety.yaml"),
                                     f.sets);
  } catch (const config::ConfigError& e) {
    std::cerr << kProg << ": config error: " << e.what() << "\n";
    return 2;
  }
  auto lcm = service::make_lcm(f, kProg, service::Source::kSafety);
  safety::SafetyNode node(*lcm, cfg, mode == "lockstep");
  std::cerr << kProg << ": " << service::channel_filter_note(*lcm) << "\n";
  service::install_signal_handlers();
  const std::int64_t t_start = service::mono_us();
  node.status().publish();
  while (!service::stop_requested()) {
    // Wait for traffic or the next wall deadline (the oldest pending sample's, the joints stream's
    // silence), whichever is first: no periodic
    // ticks (on the pinned realtime CPU each would preempt the pipeline). 20 ms at most, for the
    // status publication and the --max-runtime check.
    const std::int64_t now0 = service::mono_us();
    const std::int64_t wait_us =
        std::max<std::int64_t>(0, std::min<std::int64_t>(node.wake_deadline_us() - now0, 20000));
    bool got = false;
    const std::int64_t timeout_us = node.status().idle_wait_us(wait_us);
    if (!service::poll(*lcm, timeout_us, &got)) {
      std::cerr << kProg << ": LCM error\n";
      return 1;
    }
    const std::int64_t now = service::mono_us();
    // Back later than the wait allowed (however it ended): this process could not run, a host
    // pause (SafetyNode::tick).
    node.tick(now, now - (now0 + timeout_us));
    if (!got) node.status().publish_if_due();  // idle: the periodic status goes out now
    if (f.max_runtime_s > 0 && static_cast<double>(now - t_start) > f.max_runtime_s * 1e6) break;
  }
  node.status().publish();
  return 0;
}
