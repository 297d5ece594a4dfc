#include "detector_yaml.h"

#include <set>
#include <stdexcept>

namespace reflex::detector {

core::DetectorConfig read_detector_config(config::Reader& r) {
  core::DetectorConfig c;
  r.get("primary_method", c.primary_method);
  r.get("mo_gains_per_s", c.mo_gains_per_s);
  r.get("episode_clear_s", c.episode_clear_s);
  r.get("max_dt_s", c.max_dt_s);
  r.get("coulomb_smoothing_radps", c.coulomb_smoothing_radps);
  r.get("isolation_delay_s", c.isolation_delay_s);
  r.get("upstream_stop_window_s", c.upstream_stop_window_s);
  {
    config::Reader w = r.child("window");
    w.get("max_seq_jump", c.window.max_seq_jump);
    w.get("max_utime_jump_us", c.window.max_utime_jump_us);
    w.finish();
  }

  // thresholds: per-method entries override the defaults; defaults of methods that are not in
  // the (possibly reconfigured) bank are dropped, entries from the file must name bank methods.
  std::set<std::string> from_file;
  {
    config::Reader t = r.child("thresholds");
    if (t.node() && t.node().IsMap()) {
      for (const auto& kv : t.node()) {
        const std::string name = kv.first.as<std::string>();
        core::Vec3 v = core::Vec3::Zero();
        t.get(name, v, true);
        for (int i = 0; i < 3; ++i) t.check_positive(name, v[i]);
        c.thresholds[name] = v;
        from_file.insert(name);
      }
    }
    t.finish();
  }
  const auto names = core::method_names(c);
  const std::set<std::string> bank(names.begin(), names.end());
  for (auto it = c.thresholds.begin(); it != c.thresholds.end();) {
    if (!bank.count(it->first) && !from_file.count(it->first)) {
      it = c.thresholds.erase(it);
    } else {
      ++it;
    }
  }

  {
    config::Reader i = r.child("isolation");
    auto& is = c.isolation;
    i.get("noise_fraction", is.noise_fraction);
    i.get("platform_max_radius_m", is.platform_max_radius_m);
    i.get("line_uncertainty_m", is.line_uncertainty_m);
    i.get("friction_coefficient", is.friction_coefficient);
    i.get("link_margin_m", is.link_margin_m);
    i.get("complexity_penalty", is.complexity_penalty);
    i.get("infeasible_penalty", is.infeasible_penalty);
    i.get("unknown_cost", is.unknown_cost);
    i.finish();
  }
  {
    config::Reader k = r.child("classification");
    auto& cl = c.classification;
    k.get("onset_fraction", cl.onset_fraction);
    k.get("rise_split_s", cl.rise_split_s);
    k.get("rise_scale_s", cl.rise_scale_s);
    k.get("speed_split_mps", cl.speed_split_mps);
    k.get("speed_scale_mps", cl.speed_scale_mps);
    k.get("speed_weight", cl.speed_weight);
    k.finish();
  }
  r.finish();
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

}  // namespace reflex::detector
