// IMU mounting calibration (eq. 10): exact recovery from noise-free synthetic logs, and the
// issue's figures on logs with the bench's sensor specs.
#include <catch2/catch.hpp>

#include <cstdio>
#include <iostream>

#include "reflex/calib/imu_calib.h"
#include "synth.h"

using namespace reflex;
using namespace reflex::calib;
using core::Vec3;

namespace {

struct Case {
  const char* name;
  Vec3 p_mm, e_deg;
};
// Paper V-B / docs/testbench.md mountings.
const Case kImu1{"IMU1", Vec3(-5, 1, -97), Vec3(2.8, -5.2, 2.3)};
const Case kImu2{"IMU2", Vec3(75, 54, -97), Vec3(2.2, 3.1, 2.8)};

ImuCalibResult run(const Case& c, const test::SynthOptions& so, const ImuCalibOptions& opt,
                   double duration_s = 0.0) {
  const core::RobotConfig truth = test::robot_with_imu(c.p_mm, c.e_deg);
  const std::string path = test::tmp_path(std::string(c.name) + ".lcm");
  test::write_synthetic_log(path, truth, so);
  LogData log = read_log(path);
  std::remove(path.c_str());
  if (duration_s > 0) crop_log(log, 0.0, duration_s);
  // The services' nominal model: same kinematics, nominal mounting; z is held, so give it the
  // true height (not observable for the planar robot, see imu_calib.h).
  core::RobotConfig nominal = core::RobotConfig::imes_bench();
  core::ImuMountingConfig start;  // [0, 0, -0.1] m, 0 deg
  start.position_m[2] = c.p_mm[2] * 1e-3;
  const core::Model model(nominal);
  return calibrate_imu(model, log, start, opt, nullptr);
}

void check(const ImuCalibResult& r, const Case& c, double tol_m, double tol_deg) {
  const Vec3 dp = r.mounting.position_m - c.p_mm * 1e-3;
  const Vec3 de = r.mounting.euler_xyz_deg - c.e_deg;
  INFO(c.name << ": position error [" << dp.transpose() * 1e3 << "] mm, angle error ["
              << de.transpose() << "] deg");
  CHECK(dp.cwiseAbs().maxCoeff() <= tol_m);
  CHECK(de.cwiseAbs().maxCoeff() <= tol_deg);
}

}  // namespace

TEST_CASE("noise-free synthetic log: exact mounting recovery from the nominal mounting", "[imu]") {
  test::SynthOptions so;
  so.duration_s = 12.0;
  ImuCalibOptions opt;
  for (const Case& c : {kImu1, kImu2}) {
    const ImuCalibResult r = run(c, so, opt);
    check(r, c, 1e-6, 1e-6);
    CHECK(r.iterations < 50);
    // Closed-form guess already lands close (lever arm within 1 mm, angles within 0.05 deg).
    CHECK((r.initial.position_m - c.p_mm * 1e-3).head<2>().cwiseAbs().maxCoeff() < 1e-3);
    CHECK((r.initial.euler_xyz_deg - c.e_deg).cwiseAbs().maxCoeff() < 0.05);
    // The nominal mounting is visibly wrong, the fit exact.
    for (int ch = 0; ch < 6; ++ch) CHECK(r.after[ch].nrmse < 1e-6);
    CHECK(r.before[3].nrmse > 100 * r.after[3].nrmse);
  }
}

TEST_CASE("noise-free synthetic log with bias and delay: exact recovery of all parameters",
          "[imu]") {
  test::SynthOptions so;
  so.duration_s = 12.0;
  so.gyro_bias = Vec3(0.02, -0.03, 0.04);       // [rad/s], within the BMI160's +-3 deg/s
  so.accel_bias = Vec3(0.2, -0.15, 0.3);        // [m/s^2], within +-0.04 g
  so.imu_delay_s = 0.0035;
  ImuCalibOptions opt;
  opt.estimate_bias = true;
  opt.estimate_time_offset = true;
  const ImuCalibResult r = run(kImu2, so, opt);
  check(r, kImu2, 1e-6, 1e-6);
  CHECK((r.gyro_bias_radps - so.gyro_bias).cwiseAbs().maxCoeff() < 1e-6);
  CHECK((r.accel_bias_mps2 - so.accel_bias).cwiseAbs().maxCoeff() < 1e-6);
  CHECK(r.time_offset_s == Approx(so.imu_delay_s).margin(1e-7));
}

TEST_CASE("bench sensor noise, 20 s: within 1 mm and 0.1 deg in under 10 s", "[imu][noise]") {
  test::SynthOptions so;
  so.duration_s = 20.0;
  so.noise = true;
  ImuCalibOptions opt;
  for (const Case& c : {kImu1, kImu2}) {
    const ImuCalibResult r = run(c, so, opt);
    print_report(r, opt, std::cout);
    check(r, c, 1e-3, 0.1);
    CHECK(r.total_time_s < 10.0);
    for (int ch = 3; ch < 5; ++ch) {  // in-plane accelerometer: better after calibration
      CHECK(r.after[ch].nrmse < r.before[ch].nrmse);
      CHECK(r.after[ch].snr_db > r.before[ch].snr_db);
    }
  }
}

TEST_CASE("bench noise with bias and 3.5 ms delay: bias, delay and mounting recovered",
          "[imu][noise]") {
  test::SynthOptions so;
  so.duration_s = 20.0;
  so.noise = true;
  so.seed = 7;
  so.gyro_bias = Vec3(0.03, -0.05, 0.02);
  so.accel_bias = Vec3(-0.3, 0.25, 0.35);
  so.imu_delay_s = 0.0035;
  ImuCalibOptions opt;
  opt.estimate_bias = true;
  opt.estimate_time_offset = true;
  opt.robust = true;
  const ImuCalibResult r = run(kImu1, so, opt);
  print_report(r, opt, std::cout);
  check(r, kImu1, 1e-3, 0.1);
  CHECK(r.time_offset_s == Approx(so.imu_delay_s).margin(2e-4));
  CHECK(r.total_time_s < 10.0);
}
