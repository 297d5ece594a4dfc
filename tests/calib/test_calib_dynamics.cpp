// Dynamics identification: exact recovery from noise-free synthetic torques, and the issue's
// figures (2 % inertial, 10 % friction, validation NRMSE <= 0.03) with the bench's sensor noise.
#include <catch2/catch.hpp>

#include <cstdio>
#include <iostream>

#include "reflex/calib/dyn_ident.h"
#include "synth.h"

using namespace reflex;
using namespace reflex::calib;

namespace {

// "True robot": the bench with parameters shifted from the nominal (like imes_bench_sim.yaml).
core::RobotConfig true_robot() {
  core::RobotConfig r = core::RobotConfig::imes_bench();
  core::VecP th = r.dynamics.theta();
  for (int j = 0; j < core::kNumInertial; ++j) th[j] *= 1.0 + 0.05 * (j % 2 ? 1 : -1);
  r.dynamics.set_theta(th);
  return r;
}

DynIdentResult run(const test::SynthOptions& so, const core::RobotConfig& truth) {
  const std::string path = test::tmp_path("dyn.lcm");
  test::write_synthetic_log(path, truth, so);
  const LogData log = read_log(path);
  std::remove(path.c_str());
  const core::Model nominal(core::RobotConfig::imes_bench());
  return identify_dynamics(nominal, log, DynIdentOptions{}, nullptr);
}

}  // namespace

TEST_CASE("noise-free excitation: exact parameter recovery", "[dynamics]") {
  const core::RobotConfig truth = true_robot();
  test::SynthOptions so;
  so.duration_s = 12.0;
  const DynIdentResult r = run(so, truth);
  const core::VecP th = truth.dynamics.theta();
  for (int j = 0; j < core::kNumParams; ++j) {
    INFO(param_name(j) << ": " << r.theta[j] << " vs " << th[j]);
    CHECK(std::abs(r.theta[j] - th[j]) <= 1e-6 * std::max(1.0, std::abs(th[j])));
  }
  for (int j = 0; j < 3; ++j) CHECK(r.validation[j].nrmse < 1e-6);
}

TEST_CASE("bench noise, 20 s: 2 % inertial, 10 % friction, validation NRMSE <= 0.03",
          "[dynamics][noise]") {
  const core::RobotConfig truth = true_robot();
  test::SynthOptions so;
  so.duration_s = 20.0;
  so.noise = true;
  so.write_imu = false;
  const DynIdentResult r = run(so, truth);
  print_report(r, std::cout);
  const core::VecP th = truth.dynamics.theta();
  for (int j = 0; j < core::kNumParams; ++j) {
    INFO(param_name(j) << ": " << r.theta[j] << " vs " << th[j]);
    if (j < core::kNumInertial)
      CHECK(std::abs(r.theta[j] - th[j]) <= 0.02 * th[j]);
    else if (th[j] > 0)
      CHECK(std::abs(r.theta[j] - th[j]) <= 0.10 * th[j]);
    else
      CHECK(r.theta[j] < 0.01);  // true zero (no passive Coulomb friction): stays small
  }
  CHECK(r.validation_nrmse_mean <= 0.03);
  for (int j = 0; j < 3; ++j) CHECK(r.validation[j].nrmse <= 0.03);
}
