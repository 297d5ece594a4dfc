#include <catch2/catch.hpp>

#include "reflex/core/direct_method.h"
#include "detector_synth.h"

using namespace reflex::core;

TEST_CASE("direct method (eq. 5) returns the applied wrench on exact synthetic data", "[direct]") {
  const Model model(RobotConfig::imes_bench());
  Workspace ws;
  const Vec3 F_list[] = {Vec3(30.0, -12.0, 1.5), Vec3(-5.0, 40.0, -0.3), Vec3(0.0, 0.0, 2.0),
                         Vec3::Zero()};
  int n = 0;
  for (double t = 0.0; t < 1.0; t += 0.037) {
    const synth::State s = synth::traj(t);
    for (const Vec3& F : F_list) {
      const Vec3 tau = synth::motor_torque(model, ws, s, F);
      REQUIRE(tau.allFinite());
      const Vec3 F_hat = direct_wrench(model, ws, s.xdd, tau);
      REQUIRE((F_hat - F).norm() < 1e-9 * (1.0 + F.norm()));
      ++n;
    }
  }
  REQUIRE(n > 100);
}

TEST_CASE("direct method: an acceleration error maps through M_x", "[direct]") {
  const Model model(RobotConfig::imes_bench());
  Workspace ws;
  const synth::State s = synth::traj(0.2);
  const Vec3 F(10.0, 0.0, 0.0);
  const Vec3 tau = synth::motor_torque(model, ws, s, F);
  const Vec3 dxdd(0.5, -0.2, 1.0);
  const Vec3 F_hat = direct_wrench(model, ws, s.xdd + dxdd, tau);
  REQUIRE((F_hat - F - ws.M_x * dxdd).norm() < 1e-9);
}
