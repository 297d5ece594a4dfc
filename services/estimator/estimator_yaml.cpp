#include "estimator_yaml.h"

#include "reflex/config/field_reader.h"
#include "reflex/service/runtime.h"

namespace reflex::estimator {

void validate_estimator_config(const ServiceConfig& c) {
  core::fields::validate(c, "estimator config");  // every key's bounds (visit_fields)
  const core::EstimatorConfig& e = c.est;
  core::fields::Validator v("estimator config");
  if (e.numeric.cutoff_hz > 0.49 / e.ekf.sample_time_s)
    v.fail("numeric.cutoff_hz", "at most 0.49 / ekf.sample_time_s = " + core::fields::number(0.49 / e.ekf.sample_time_s),
           core::fields::number(e.numeric.cutoff_hz));
  if (e.imu_delay_ms * 1e-3 / e.ekf.sample_time_s > e.history_samples - 2)
    v.fail("pairing.history_samples", "at least imu_delay_ms / sample time + 2 (the re-filter window)",
           std::to_string(e.history_samples));
}

ServiceConfig read_estimator_config(config::Reader& r) {
  ServiceConfig c;
  config::read_fields(r, c);
  r.finish();
  c.est.numeric.sample_time_s = c.est.ekf.sample_time_s;  // the baseline runs at the filter's rate
  try {
    validate_estimator_config(c);
  } catch (const std::invalid_argument& e) {
    throw config::ConfigError(r.file() + ": " + e.what());
  }
  return c;
}

ServiceConfig load_estimator_config(const std::string& path, const std::vector<std::string>& sets) {
  config::Reader r = config::load_service_config(path, sets);
  return read_estimator_config(r);
}

ServiceConfig estimator_config_from_flags(const std::string& config_flag, const std::vector<std::string>& sets,
                                          const std::string& source_dir) {
  return load_estimator_config(service::resolve_or(config_flag, "config/estimator.yaml", source_dir), sets);
}

}  // namespace reflex::estimator
