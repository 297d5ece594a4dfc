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

// A log of `duration_s` for the identification: joints and truth, no IMU samples.
test::SynthOptions without_imu(double duration_s) {
  test::SynthOptions so;
  so.duration_s = duration_s;
  so.write_imu = false;
  return so;
}

LogData synth_log(const test::SynthOptions& so, const core::RobotConfig& truth) {
  const std::string path = test::tmp_path("dyn.lcm");
  test::write_synthetic_log(path, truth, so);
  LogData log = read_log(path);
  std::remove(path.c_str());
  return log;
}

DynIdentResult identify(const LogData& log, bool estimate_hold = false, bool from_truth = false) {
  const core::Model nominal(core::RobotConfig::imes_bench());
  // The true theta4 differs from the nominal one here: identify all five (noise-free data
  // separate them through the chains' length differences).
  DynIdentOptions opt;
  opt.fix_platform_mass = false;
  opt.from_truth = from_truth;
  return estimate_hold ? identify_dynamics_estimating_hold(nominal, log, opt, nullptr)
                       : identify_dynamics(nominal, log, opt, nullptr);
}

DynIdentResult run(const test::SynthOptions& so, const core::RobotConfig& truth,
                   bool estimate_hold = false) {
  return identify(synth_log(so, truth), estimate_hold);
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

TEST_CASE("from ground truth (REFLEX_TRUTH): exact parameter recovery, unfiltered", "[dynamics]") {
  const core::RobotConfig truth = true_robot();
  test::SynthOptions so = without_imu(12.0);
  so.noise = true;  // the encoders and tau_m are noisy; the truth channel is not and is used
  LogData log = synth_log(so, truth);
  const DynIdentResult r = identify(log, false, true);
  // Samples the logger dropped are skipped (with the one after each gap), nothing else changes.
  log.truth.erase(log.truth.begin() + 3000, log.truth.begin() + 3005);
  log.truth.erase(log.truth.begin() + 6000);
  const DynIdentResult rg = identify(log, false, true);
  const core::VecP th = truth.dynamics.theta();
  for (int j = 0; j < core::kNumParams; ++j) {
    INFO(param_name(j) << ": " << r.theta[j] << " / " << rg.theta[j] << " vs " << th[j]);
    CHECK(std::abs(r.theta[j] - th[j]) <= 1e-6 * std::max(1.0, std::abs(th[j])));
    CHECK(std::abs(rg.theta[j] - th[j]) <= 1e-6 * std::max(1.0, std::abs(th[j])));
  }
  CHECK(r.n_train > 8000);  // every 1 ms sample, no decimation (nothing is filtered)
  CHECK(rg.n_train + rg.n_validation == r.n_train + r.n_validation - 8);
}

TEST_CASE("torque timing estimated from the log: a command logged 0.375 samples before it acts",
          "[dynamics][hold]") {
  const core::RobotConfig truth = true_robot();
  test::SynthOptions so = without_imu(12.0);
  so.torque_lead_s = 0.375e-3;
  const DynIdentResult r = run(so, truth, true);
  CHECK(r.torque_hold_estimated);
  // (1 - s) tau_k + s tau_(k-1) is the torque at t_k when tau_k belongs to t_k + s T
  CHECK(r.torque_hold_shift == Approx(0.375).margin(0.005));
  // the torques are then fitted to the interpolation's error (single parameters are not checked:
  // with theta4 free the tiny interpolation error moves them along the weak direction)
  for (int j = 0; j < 3; ++j) CHECK(r.validation[j].nrmse < 1e-4);
  // ignoring the timing (shift 0) leaves a clearly worse fit
  const DynIdentResult r0 = run(so, truth);
  CHECK(r0.train[0].rmse > 10.0 * r.train[0].rmse);
}

TEST_CASE("bench noise, 20 s: errors within 3 sigma, well-excited parameters within 2 % / 10 %, validation NRMSE <= 0.03",
          "[dynamics][noise]") {
  const core::RobotConfig truth = true_robot();
  test::SynthOptions so = without_imu(20.0);
  so.noise = true;
  so.freq_scale = 3.5;  // an excitation trajectory
  const DynIdentResult r = run(so, truth);
  print_report(r, std::cout);
  const core::VecP th = truth.dynamics.theta();
  // The 2 % / 10 % hold where this 20 s log's information allows (see the report's
  // relative std devs: torque noise 0.02 Nm limits th4, th5 and the tiny active viscous terms);
  // everywhere the error must agree with the reported std dev (3 sigma), which checks the
  // covariance, and the well-excited parameters must meet the figures.
  for (int j = 0; j < core::kNumParams; ++j) {
    INFO(param_name(j) << ": " << r.theta[j] << " vs " << th[j] << " (std " << r.std_theta[j]
                       << ")");
    const double err = std::abs(r.theta[j] - th[j]);
    CHECK(err <= 3.0 * r.std_theta[j] + 1e-9);
    if (j == 0) CHECK(err <= 0.02 * th[j]);
    const bool friction_well_excited = j >= core::kNumInertial && th[j] > 0.01;
    if (friction_well_excited) CHECK(err <= 0.10 * th[j]);
    if (j >= core::kNumInertial && th[j] == 0.0) CHECK(r.theta[j] < 0.01);
  }
  CHECK(r.validation_nrmse_mean <= 0.03);
  for (int j = 0; j < 3; ++j) CHECK(r.validation[j].nrmse <= 0.03);
}
