// EthercatBackend's start-up against the emulated bus (first-order plant, no MuJoCo): what it
// refuses before sample 0, with the message naming what differs. The whole backend through the
// MuJoCo world: test_ethercat_backend.py.
#include <catch2/catch.hpp>

#include <string>

#include "bus_fixture.h"
#include "ethercat_backend.h"
#include "reflex/config/robot_yaml.h"

using namespace reflex;
using namespace reflex::ethercat;
using Catch::Matchers::Contains;

namespace {
const std::string kBenchB = std::string(REFLEX_SOURCE_DIR) + "/config/hardware/imes_bench.yaml";
const std::string kEmuB = std::string(REFLEX_BIN_DIR) + "/reflex-ethercat-emu";
const std::string kRobotB = std::string(REFLEX_SOURCE_DIR) + "/config/robots/imes_bench_sim.yaml";
}  // namespace

TEST_CASE("EthercatBackend refuses a sample period other than the bus cycle before it opens the bus",
          "[ethercat][backend]") {
  EthercatBackend be(load_hardware(kBenchB, {"bus.interface=nonexistent0"}), config::load_robot(kRobotB));
  robot::BackendStart bs;
  bs.sample_period_s = 0.002;
  CHECK_THROWS_WITH(be.start(bs), Contains("sample_period_s (0.002") && Contains("differs from bus.cycle_time_ms"));
  // The right period, a missing interface: named.
  bs.sample_period_s = 0.001;
  CHECK_THROWS_WITH(be.start(bs), Contains("no network interface 'nonexistent0'"));
}

TEST_CASE("EthercatBackend: a robot away from the trajectory's start is refused, the drives left disabled",
          "[ethercat][backend]") {
  const std::string why = testing::make_bus_namespace();
  if (!why.empty()) {
    WARN("skipped: " << why);
    return;
  }
  testing::EmulatorProcess emu(kEmuB, kBenchB, {});
  // The first-order plant stands at q = 0.436 rad on every joint; the trajectory starts 5 cm away.
  const core::RobotConfig robot = config::load_robot(kRobotB);
  const core::Model model(robot);
  core::Vec3 x_plant(0.0, 0.0, 0.0);
  REQUIRE(model.forward_kinematics(core::Vec3(0.436, 0.436, 0.436), x_plant) == core::FkStatus::kConverged);
  EthercatBackend be(load_hardware(kBenchB, {"bus.interface=ecm0"}), robot);
  robot::BackendStart bs;
  bs.sample_period_s = 0.001;
  bs.x0_E = x_plant + core::Vec3(0.05, 0.0, 0.0);
  CHECK_THROWS_WITH(be.start(bs), Contains("the trajectory starts at") && Contains("move it there first"));
  // At the plant's own pose it starts, and sample 0's state is that pose at rest.
  EthercatBackend ok(load_hardware(kBenchB, {"bus.interface=ecm0"}), robot);
  bs.x0_E = x_plant;
  REQUIRE_NOTHROW(ok.start(bs));
  core::Vec3 x, xd;
  ok.platform_state(0, x, xd);
  CHECK((x - x_plant).norm() < 1e-4);  // the encoders resolve 2 pi / 2^20 = 6e-6 rad
  CHECK(xd.norm() < 1e-9);
  CHECK_FALSE(ok.status().fault);
}
