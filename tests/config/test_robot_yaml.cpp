// Robot description YAML: the shipped files load, and every class of bad input stops with a
// message naming file, key, expected and actual value.
#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <regex>
#include <string>
#include <vector>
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

TEST_CASE("bad robot files are rejected, naming the key and what is wrong", "[config]") {
  struct Case {
    const char* what;
    const char* from;  // a piece of the shipped file ...
    const char* to;    // ... replaced by this
    std::vector<const char*> named;  // all in the message
  };
  const Case cases[] = {
      {"unknown key", "com: {s1_m: 0.29", "com: {s1_mm: 0.29", {"com.s1_mm", "unknown key"}},
      {"wrong type", "joint_radius_m: 0.107", "joint_radius_m: big",
       {"platform.joint_radius_m", "expected a number", "'big'"}},
      {"missing required value", "l1_m: 0.58121, ", "", {"chains[1].l1_m", "missing"}},
      {"non-physical mass", "m2_kg: 0.75", "m2_kg: -0.75", {"mass.m2_kg", "> 0", "-0.75"}},
      {"non-physical link length", "l2_m: 0.61975", "l2_m: 0", {"chains[2].l2_m"}},
      {"unreachable home pose", "position_m: [0.0, 0.0], phi_deg", "position_m: [2.0, 0.0], phi_deg",
       {"'home'", "unreachable"}},
      // phi = 49 deg at the centre is a direct-kinematics singularity of the bench (see test_core)
      {"singular home pose", "phi_deg: 0.0}", "phi_deg: 49.05}", {"'home'"}},
  };
  for (const Case& c : cases) {
    INFO(c.what);
    const std::string m = error_of(c.from, c.to);
    for (const char* n : c.named) CHECK(m.find(n) != std::string::npos);
  }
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
