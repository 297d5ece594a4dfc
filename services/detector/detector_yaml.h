// Detector configuration from YAML (config/detector.yaml) on top of core::DetectorConfig's
// defaults, strict (unknown keys rejected), then validated. Start-up only; throws ConfigError.
#pragma once

#include <string>
#include <vector>

#include "reflex/config/yaml_reader.h"
#include "reflex/core/detector.h"

namespace reflex::detector {

// path: YAML file (may be empty: defaults only). sets: --set dotted.key=value overrides.
core::DetectorConfig load_detector_config(const std::string& path,
                                          const std::vector<std::string>& sets = {});
// As reflex-detector takes it (and reflex-inproc's --detector-config / --detector-set): --config
// FILE (default config/detector.yaml, found as service::resolve_or finds it) and --set.
core::DetectorConfig detector_config_from_flags(const std::string& config_flag,
                                                const std::vector<std::string>& sets,
                                                const std::string& source_dir);
// From an already-loaded mapping (e.g. a launch file's section).
core::DetectorConfig read_detector_config(config::Reader& r);

}  // namespace reflex::detector
