#include "safety_yaml.h"

#include <stdexcept>
#include <tuple>
#include <vector>

namespace reflex::safety {

core::SafetyConfig read_safety_config(config::Reader& r) {
  core::SafetyConfig c;
  r.get("primary_method", c.primary_method);
  for (auto [key, allowed, out] :
       {std::tuple<const char*, std::vector<std::string>, core::SafetyMode*>{
            "collision_reaction", {"stop", "retract"}, &c.collision_reaction},
        {"clamping_reaction", {"release", "retract", "stop"}, &c.clamping_reaction}}) {
    if (!r.has(key)) continue;
    std::string s;
    r.get(key, s);
    r.check_one_of(key, s, allowed);
    core::parse_reaction(s, *out);
  }
  r.get_range("retract_distance_m", c.retract_distance_m, 0.0, 0.2);
  r.get_range("retract_rotation_rad", c.retract_rotation_rad, 0.0, 0.5);
  r.get_range("release_distance_m", c.release_distance_m, 0.0, 0.2);
  r.get_range("release_rotation_rad", c.release_rotation_rad, 0.0, 0.5);
  r.get_range("release_length_m", c.release_length_m, 1e-3, 10.0);
  r.get_range("release_min_speed_mps", c.release_min_speed_mps, 0.0, 10.0);
  r.get_range("reaction_duration_s", c.reaction_duration_s, 1e-3, 10.0);
  r.get_range("stale_sample_us", c.stale_sample_us, 1.0, 1e7);
  r.get_range("stale_wall_realtime_us", c.stale_wall_realtime_us, 1.0, 1e7);
  r.get_range("stale_wall_lockstep_us", c.stale_wall_lockstep_us, 1.0, 6e7);
  r.get_range("joints_silence_realtime_us", c.joints_silence_realtime_us, 1.0, 1e7);
  r.get_range("joints_silence_lockstep_us", c.joints_silence_lockstep_us, 1.0, 6e7);
  r.get_range("max_seq_gap", c.max_seq_gap, 0, 1000);
  {
    config::Reader w = r.child("window");
    w.get_range("max_seq_jump", c.window.max_seq_jump, 1.0, 1e9);
    w.get_range("max_utime_jump_us", c.window.max_utime_jump_us, 1.0, 1e12);
    w.finish();
  }
  r.get("upstream_services", c.upstream_services);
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

}  // namespace reflex::safety
