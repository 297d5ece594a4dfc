// Estimator service configuration (config/estimator.yaml): the core's EstimatorConfig plus the
// service's freshness settings, read strictly on top of the defaults.
#pragma once

#include <string>
#include <vector>

#include "reflex/config/yaml_reader.h"
#include "reflex/core/estimator.h"
#include "reflex/core/stream_guard.h"

namespace reflex::estimator {

struct ServiceConfig {
  core::EstimatorConfig est{};
  // [ms] wall time without any joint sample after which the service reports STALE, (0, 3.6e6].
  double input_timeout_ms = 100.0;
  // [ms] a joint sample whose publish_mono_us is older than this on arrival is stale (same-host
  // monotonic clocks); 0 disables the check (log replay, hardware on another host), [0, 1e4].
  double max_input_age_ms = 0.0;
  // [ms] status message period (also published on every state change), [1, 6e4].
  double status_period_ms = 100.0;
  // Plausibility window of the REFLEX_JOINTS and REFLEX_IMU streams (core/stream_guard.h):
  // max_seq_jump [samples] 1..1e9, max_utime_jump_us [us] 1..1e12.
  core::StreamWindow window{};
};

// The whole file's keys (core/fields.h): the core's groups, then service and window.
template <class V>
void visit_fields(V& v, ServiceConfig& c) {
  using core::fields::closed;
  using core::fields::open_closed;
  visit_fields(v, c.est);
  v.group("service", "", [&](V& g) {
    g.field("input_timeout_ms", c.input_timeout_ms, {"ms", open_closed(0, 3.6e6), "wall time without joint samples: status STALE"});
    g.field("max_input_age_ms", c.max_input_age_ms, {"ms", closed(0, 1e4), "joint sample older than this on arrival (0: off)"});
    g.field("status_period_ms", c.status_period_ms, {"ms", closed(1, 6e4), "status message period"});
  });
  v.group("window", "plausibility of the REFLEX_JOINTS / REFLEX_IMU streams",
          [&](V& g) { visit_fields(g, c.window); });
}
// Bounds of every key and the rules across keys; throws std::invalid_argument naming the key.
void validate_estimator_config(const ServiceConfig& c);

// Reads `r` (whole file); throws config::ConfigError naming file, key, expected, actual.
ServiceConfig read_estimator_config(config::Reader& r);
// Loads path (empty: defaults only) and applies --set overrides.
ServiceConfig load_estimator_config(const std::string& path, const std::vector<std::string>& sets);
// As reflex-estimator takes it (and reflex-inproc's --estimator-config / --estimator-set):
// --config FILE (default config/estimator.yaml; a relative path as service::resolve_or finds it)
// and the --set overrides.
ServiceConfig estimator_config_from_flags(const std::string& config_flag, const std::vector<std::string>& sets,
                                          const std::string& source_dir);

}  // namespace reflex::estimator
