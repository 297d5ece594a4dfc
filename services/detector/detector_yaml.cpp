#include "detector_yaml.h"

#include "reflex/config/field_reader.h"
#include "reflex/service/runtime.h"

#include <set>
#include <stdexcept>

namespace reflex::detector {

core::DetectorConfig read_detector_config(config::Reader& r) {
  core::DetectorConfig c;
  // thresholds: the file's entries override the defaults; defaults of methods that are not in
  // the (possibly reconfigured) bank are dropped, entries from the file must name bank methods.
  std::set<std::string> from_file;
  if (r.has("thresholds") && r.node()["thresholds"].IsMap())
    for (const auto& kv : r.node()["thresholds"]) from_file.insert(kv.first.as<std::string>());
  config::read_fields(r, c);  // every key of core::visit_fields(V&, DetectorConfig&)
  r.finish();
  const auto names = core::method_names(c);
  const std::set<std::string> bank(names.begin(), names.end());
  for (auto it = c.thresholds.begin(); it != c.thresholds.end();) {
    if (!bank.count(it->first) && !from_file.count(it->first)) {
      it = c.thresholds.erase(it);
    } else {
      ++it;
    }
  }
  try {
    core::validate_detector_config(c);
  } catch (const std::invalid_argument& e) {
    throw config::ConfigError(r.file() + ": " + e.what());
  }
  return c;
}

core::DetectorConfig load_detector_config(const std::string& path,
                                          const std::vector<std::string>& sets) {
  config::Reader r = config::load_service_config(path, sets);
  return read_detector_config(r);
}

core::DetectorConfig detector_config_from_flags(const std::string& config_flag,
                                                const std::vector<std::string>& sets,
                                                const std::string& source_dir) {
  return load_detector_config(service::resolve_or(config_flag, "config/detector.yaml", source_dir), sets);
}

}  // namespace reflex::detector
