// Robot description YAML: the shipped files load, and every class of bad input stops with a
// message naming file, key, expected and actual value.
#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <regex>
#include <sys/stat.h>
#include <unistd.h>

#include "reflex/config/robot_yaml.h"
#include "reflex/core/model.h"

using namespace reflex;

namespace {
const std::string kRobot = std::string(REFLEX_SOURCE_DIR) + "/config/robots/imes_bench.yaml";

std::string read_all(const std::string& p) {
  std::ifstream f(p);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// Writes the shipped robot file with `from` replaced by `to` and returns the error message.
std::string error_of(const std::string& from, const std::string& to) {
  std::string text = read_all(kRobot);
  const auto pos = text.find(from);
  REQUIRE(pos != std::string::npos);
  text.replace(pos, from.size(), to);
  const std::string path = "/tmp/reflex_test_robot_" + std::to_string(::getpid()) + ".yaml";
  { std::ofstream(path) << text; }
  std::string msg;
  try {
    config::load_robot(path);
  } catch (const config::ConfigError& e) {
    msg = e.what();
  }
  std::remove(path.c_str());
  REQUIRE_FALSE(msg.empty());
  CHECK(msg.find(path) != std::string::npos);  // names the file
  return msg;
}
}  // namespace

TEST_CASE("shipped robot files load and agree with the bench", "[config]") {
  const core::RobotConfig r = config::load_robot(kRobot);
  CHECK(r.chains[1].l1_m == 0.58121);
  CHECK(r.chains[2].base_angle_rad == Approx(330.4901 * core::kDegToRad));
  CHECK(r.imu.position_m.z() == -0.097);
  // the explicit minimal parameters equal those derived from the mass properties
  const auto th = core::minimal_inertial(r.mass, r.com, (0.58152 + 0.58121 + 0.58215) / 3);
  for (int k = 0; k < 5; ++k) CHECK(r.dynamics.inertial[k] == Approx(th[k]).epsilon(1e-5));
  const core::RobotConfig s = config::load_robot(std::string(REFLEX_SOURCE_DIR) + "/config/robots/imes_bench_sim.yaml");
  CHECK(s.dynamics.friction[1].coulomb_passive_Nm == 0.0381);
}

TEST_CASE("unknown key is rejected", "[config]") {
  const std::string m = error_of("com: {s1_m: 0.29", "com: {s1_mm: 0.29");
  CHECK(m.find("com.s1_mm") != std::string::npos);
  CHECK(m.find("unknown key") != std::string::npos);
}

TEST_CASE("wrong type is rejected", "[config]") {
  const std::string m = error_of("joint_radius_m: 0.107", "joint_radius_m: big");
  CHECK(m.find("platform.joint_radius_m") != std::string::npos);
  CHECK(m.find("expected a number") != std::string::npos);
  CHECK(m.find("'big'") != std::string::npos);
}

TEST_CASE("missing required value is rejected", "[config]") {
  const std::string m = error_of("l1_m: 0.58121, ", "");
  CHECK(m.find("chains[1].l1_m") != std::string::npos);
  CHECK(m.find("missing") != std::string::npos);
}

TEST_CASE("non-physical mass is rejected", "[config]") {
  const std::string m = error_of("m2_kg: 0.75", "m2_kg: -0.75");
  CHECK(m.find("mass.m2_kg") != std::string::npos);
  CHECK(m.find("> 0") != std::string::npos);
  CHECK(m.find("-0.75") != std::string::npos);
}

TEST_CASE("non-physical link length is rejected", "[config]") {
  const std::string m = error_of("l2_m: 0.61975", "l2_m: 0");
  CHECK(m.find("chains[2].l2_m") != std::string::npos);
}

TEST_CASE("unreachable home pose is rejected", "[config]") {
  const std::string m = error_of("position_m: [0.0, 0.0], phi_deg", "position_m: [2.0, 0.0], phi_deg");
  CHECK(m.find("'home'") != std::string::npos);
  CHECK(m.find("unreachable") != std::string::npos);
}

TEST_CASE("singular home pose is rejected", "[config]") {
  // phi = 49 deg at the centre is a direct-kinematics singularity of the bench (see test_core)
  const std::string m = error_of("phi_deg: 0.0}", "phi_deg: 49.05}");
  CHECK(m.find("'home'") != std::string::npos);
}

TEST_CASE("dotted overrides apply and bad ones are named", "[config]") {
  YAML::Node n = YAML::Load("sim: {imu: {delay_ms: 0}}\nseed: 1\n");
  config::apply_override(n, "sim.imu.delay_ms=3", "--set");
  config::apply_override(n, "sim.imu.position_m=[0.075, 0.054, -0.097]", "--set");
  CHECK(n["sim"]["imu"]["delay_ms"].as<int>() == 3);
  CHECK(n["sim"]["imu"]["position_m"][1].as<double>() == 0.054);
  CHECK_THROWS_WITH(config::apply_override(n, "seed", "--set"), Catch::Contains("dotted.key=value"));
  CHECK_THROWS_WITH(config::apply_override(n, "seed.x=1", "--set"), Catch::Contains("not a mapping"));
}

TEST_CASE("atomic write leaves no partial file on failure", "[config]") {
  const std::string dir = "/tmp/reflex_test_nodir_" + std::to_string(::getpid()) + "/x.yaml";
  CHECK_THROWS_AS(config::write_file_atomic(dir, "a: 1\n"), config::ConfigError);
  const std::string ok = "/tmp/reflex_test_atomic_" + std::to_string(::getpid()) + ".yaml";
  config::write_file_atomic(ok, config::imu_yaml(core::ImuMountingConfig{}));
  const YAML::Node n = YAML::LoadFile(ok);
  CHECK(n["imu"]["position_m"][2].as<double>() == -0.1);
  std::remove(ok.c_str());
}
