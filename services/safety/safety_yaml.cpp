#include "safety_yaml.h"

#include "reflex/config/field_reader.h"
#include "reflex/service/runtime.h"

#include <stdexcept>
#include <tuple>
#include <vector>

namespace reflex::safety {

core::SafetyConfig read_safety_config(config::Reader& r) {
  core::SafetyConfig c;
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
