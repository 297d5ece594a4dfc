#include "safety_yaml.h"

#include "reflex/config/field_reader.h"
#include "reflex/service/runtime.h"

#include <stdexcept>
#include <tuple>
#include <vector>

namespace reflex::safety {

core::SafetyConfig read_safety_config(config::Reader& r) {
  core::SafetyConfig c;
  // Refused, not a deprecation warning: an old file may name another method than the detector,
  // and carrying on with a warning would silently change which method stops the robot.
  if (r.has("primary_method"))
    throw config::ConfigError(
        r.file() + ": safety config: key 'primary_method' was removed: the detector names its primary "
        "method (primary_method in the detector config, e.g. config/detector.yaml) in every wrench and "
        "contact event and the safety reacts to that one; delete the key here (and set the method in "
        "the detector config, or `--set detector:primary_method=...`), got '" +
        r.node()["primary_method"].as<std::string>("?") + "'");
  config::read_fields(r, c);  // every key of core::visit_fields(V&, SafetyConfig&)
  r.finish();
  try {
    core::validate_safety_config(c);
  } catch (const std::invalid_argument& e) {
    throw config::ConfigError(r.file() + ": " + e.what());
  }
  return c;
}

core::SafetyConfig load_safety_config(const std::string& path, const std::vector<std::string>& sets) {
  config::Reader r = config::load_service_config(path, sets);
  return read_safety_config(r);
}

core::SafetyConfig safety_config_from_flags(const std::string& config_flag, const std::vector<std::string>& sets,
                                            const std::string& source_dir) {
  return load_safety_config(service::resolve_or(config_flag, "config/safety.yaml", source_dir), sets);
}

}  // namespace reflex::safety
