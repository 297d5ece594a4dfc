#include <catch2/catch.hpp>
#include "reflex/core/model.h"
using namespace reflex::core;
TEST_CASE("home pose IK sanity") {
  Model m(RobotConfig::imes_bench());
  Workspace ws;
  REQUIRE(m.kinematics(Vec3::Zero(), Vec3::Zero(), ws));
  for (int i = 0; i < 3; ++i) printf("chain %d q = %f %f %f deg\n", i, ws.q[3*i]/kDegToRad, ws.q[3*i+1]/kDegToRad, ws.q[3*i+2]/kDegToRad);
  printf("det_dk %f det_ik %f\n", ws.det_dk, ws.det_ik);
}
