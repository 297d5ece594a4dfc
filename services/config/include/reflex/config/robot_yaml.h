// Robot description from YAML (config/robots/*.yaml), read on top of RobotConfig's defaults and
// validated: geometry, dynamics, IMU mounting, limits, and that the home pose is reachable and
// not singular. Errors throw ConfigError naming file, key, expected and actual value.
#pragma once

#include <string>

#include "reflex/config/yaml_reader.h"
#include "reflex/core/robot_config.h"

namespace reflex::config {

// Reads the robot file at path. `section` selects a sub-map (e.g. "" for the whole file).
core::RobotConfig load_robot(const std::string& path);
// Reads a robot description from an already-loaded mapping (e.g. a scenario's `sim.robot`).
core::RobotConfig read_robot(Reader& r);
// Physical validation of a parsed config (also done by read_robot). Throws ConfigError.
void validate_robot(const core::RobotConfig& cfg, const std::string& file);

// Writes YAML text of the keys that reflex-calib outputs (imu.*, dynamics.*), for fragments.
std::string imu_yaml(const core::ImuMountingConfig& imu);
std::string dynamics_yaml(const core::DynamicsConfig& d);

// Writes text to path atomically (temporary file in the same folder, then rename).
// Throws ConfigError naming the path if it cannot.
void write_file_atomic(const std::string& path, const std::string& text);

}  // namespace reflex::config
