// Safety configuration from YAML (config/safety.yaml) on top of core::SafetyConfig's defaults,
// strict, validated. Start-up only; throws config::ConfigError.
#pragma once

#include <string>
#include <vector>

#include "reflex/config/yaml_reader.h"
#include "reflex/core/safety.h"

namespace reflex::safety {

core::SafetyConfig load_safety_config(const std::string& path,
                                      const std::vector<std::string>& sets = {});
core::SafetyConfig read_safety_config(config::Reader& r);
// As reflex-safety takes it (and reflex-inproc's --safety-config / --safety-set): --config FILE
// (default config/safety.yaml, found as service::resolve_or finds it) and --set.
core::SafetyConfig safety_config_from_flags(const std::string& config_flag, const std::vector<std::string>& sets,
                                            const std::string& source_dir);

}  // namespace reflex::safety
