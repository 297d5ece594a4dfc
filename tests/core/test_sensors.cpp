// Sensor models (core/sensor_model.h): noise std, bias and quantisation against the configured
// spec over 10 s of 1 kHz samples, and seeded determinism.
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "reflex/core/sensor_model.h"

using namespace reflex::core;

namespace {
constexpr int kN = 10000;  // 10 s at 1 kHz

struct Stats {
  double mean = 0, std = 0;
};
Stats stats(const std::vector<double>& v) {
  Stats s;
  for (double x : v) s.mean += x;
  s.mean /= v.size();
  for (double x : v) s.std += (x - s.mean) * (x - s.mean);
  s.std = std::sqrt(s.std / (v.size() - 1));
  return s;
}
// Relative tolerance of a sample std over N normal samples: 1/sqrt(2N) per sigma; allow 4.
const double kStdTol = 4.0 / std::sqrt(2.0 * kN);
}  // namespace

TEST_CASE("Encoder noise and quantisation match the ECN1313 spec", "[bridge][sensors]") {
  EncoderConfig cfg;  // 4e-4 deg, 1.2e-5 deg
  EncoderModel enc(cfg, 42);
  const Vec3 q(0.3, -1.1, 2.0);
  std::vector<double> e[3];
  for (int k = 0; k < kN; ++k) {
    const Vec3 m = enc.measure(q);
    for (int i = 0; i < 3; ++i) {
      e[i].push_back(m[i] - q[i]);
      const double steps = m[i] / cfg.resolution_rad;
      REQUIRE(std::abs(steps - std::round(steps)) < 1e-6);
    }
  }
  const double sigma = std::sqrt(cfg.noise_rad * cfg.noise_rad +
                                 cfg.resolution_rad * cfg.resolution_rad / 12.0);
  for (int i = 0; i < 3; ++i) {
    const Stats s = stats(e[i]);
    CHECK(std::abs(s.mean) < 4.0 * sigma / std::sqrt(kN) + cfg.resolution_rad / 2);
    CHECK(s.std == Approx(sigma).epsilon(kStdTol));
  }
  CHECK(sigma / kDegToRad == Approx(4e-4).epsilon(1e-3));
}

TEST_CASE("Torque-from-current noise matches its configuration", "[bridge][sensors]") {
  TorqueSensorConfig cfg;
  cfg.noise_Nm = 0.05;
  TorqueSensorModel t(cfg, 7);
  std::vector<double> e;
  for (int k = 0; k < kN; ++k) e.push_back(t.measure(Vec3(1.0, 2.0, 3.0))[1] - 2.0);
  const Stats s = stats(e);
  CHECK(std::abs(s.mean) < 4.0 * cfg.noise_Nm / std::sqrt(kN));
  CHECK(s.std == Approx(cfg.noise_Nm).epsilon(kStdTol));
}

TEST_CASE("Torque from the drive's current value is quantised to its resolution", "[bridge][sensors]") {
  // CiA 402 0x6077 is an int16 in per mille of the rated current: the bench profile's 0.02 Nm.
  TorqueSensorConfig cfg;
  cfg.noise_Nm = 0.05;
  cfg.resolution_Nm = 0.02;
  TorqueSensorModel t(cfg, 7);
  std::vector<double> e;
  for (int k = 0; k < kN; ++k) {
    const Vec3 m = t.measure(Vec3(1.0, 2.0, 3.0));
    for (int i = 0; i < 3; ++i) CHECK(std::abs(m[i] / 0.02 - std::round(m[i] / 0.02)) < 1e-9);
    e.push_back(m[1] - 2.0);
  }
  // Quantisation adds res^2 / 12 to the variance.
  CHECK(stats(e).std == Approx(std::sqrt(0.05 * 0.05 + 0.02 * 0.02 / 12.0)).epsilon(kStdTol));
}

TEST_CASE("IMU noise density, bias and resolution match the BMI160 spec", "[bridge][sensors]") {
  ImuNoiseConfig cfg;
  // Spec figures: 180 ug/sqrt(Hz), 0.007 deg/s/sqrt(Hz) over 500 Hz; +-0.04 g, +-3 deg/s.
  CHECK(cfg.accel_sigma() == Approx(180e-6 * kStandardGravity * std::sqrt(500.0)));
  CHECK(cfg.gyro_sigma() == Approx(0.007 * kDegToRad * std::sqrt(500.0)));
  ImuNoiseModel imu(cfg, 1234);
  const Vec3 f(0.3, -0.2, 9.81), w(0.1, -0.05, 1.5);
  std::vector<double> ea[3], ew[3];
  for (int k = 0; k < kN; ++k) {
    Vec3 fm, wm;
    imu.measure(f, w, fm, wm);
    for (int i = 0; i < 3; ++i) {
      ea[i].push_back(fm[i] - f[i]);
      ew[i].push_back(wm[i] - w[i]);
      REQUIRE(std::abs(fm[i] / cfg.accel_resolution - std::round(fm[i] / cfg.accel_resolution)) < 1e-6);
      REQUIRE(std::abs(wm[i] / cfg.gyro_resolution - std::round(wm[i] / cfg.gyro_resolution)) < 1e-6);
    }
  }
  for (int i = 0; i < 3; ++i) {
    const Stats a = stats(ea[i]), g = stats(ew[i]);
    const double sa = std::hypot(cfg.accel_sigma(), cfg.accel_resolution / std::sqrt(12.0));
    const double sg = std::hypot(cfg.gyro_sigma(), cfg.gyro_resolution / std::sqrt(12.0));
    CHECK(a.std == Approx(sa).epsilon(kStdTol));
    CHECK(g.std == Approx(sg).epsilon(kStdTol));
    // The measured offset is the drawn bias (to 4 sigma of the mean + half a step).
    CHECK(std::abs(a.mean - imu.accel_bias()[i]) < 4 * sa / std::sqrt(kN) + cfg.accel_resolution);
    CHECK(std::abs(g.mean - imu.gyro_bias()[i]) < 4 * sg / std::sqrt(kN) + cfg.gyro_resolution);
    CHECK(std::abs(imu.accel_bias()[i]) <= cfg.accel_bias_max);
    CHECK(std::abs(imu.gyro_bias()[i]) <= cfg.gyro_bias_max);
  }
}

TEST_CASE("IMU biases are drawn uniformly within the bias bound per run", "[bridge][sensors]") {
  ImuNoiseConfig cfg;
  double amin = 1e9, amax = -1e9, sum2 = 0;
  const int runs = 400;
  for (int s = 0; s < runs; ++s) {
    ImuNoiseModel imu(cfg, derive_seed(99, s));
    for (int i = 0; i < 3; ++i) {
      const double b = imu.accel_bias()[i] / cfg.accel_bias_max;
      amin = std::min(amin, b);
      amax = std::max(amax, b);
      sum2 += b * b;
    }
  }
  CHECK(amin >= -1.0);
  CHECK(amax <= 1.0);
  CHECK(amin < -0.95);
  CHECK(amax > 0.95);
  CHECK(sum2 / (3 * runs) == Approx(1.0 / 3.0).epsilon(0.1));  // variance of U(-1, 1)
}

TEST_CASE("Same seed gives the same noise and another seed other noise", "[bridge][sensors]") {
  ImuNoiseConfig cfg;
  ImuNoiseModel a(cfg, 5), b(cfg, 5), c(cfg, 6);
  bool differ = false;
  for (int k = 0; k < 1000; ++k) {
    Vec3 fa, wa, fb, wb, fc, wc;
    a.measure(Vec3::Zero(), Vec3::Zero(), fa, wa);
    b.measure(Vec3::Zero(), Vec3::Zero(), fb, wb);
    c.measure(Vec3::Zero(), Vec3::Zero(), fc, wc);
    REQUIRE((fa.array() == fb.array()).all());
    REQUIRE((wa.array() == wb.array()).all());
    differ = differ || (fa - fc).norm() > 0;
  }
  CHECK(differ);
  // Box-Muller normal: standard moments.
  Rng r(11);
  double m = 0, v = 0;
  for (int k = 0; k < 100000; ++k) {
    const double x = r.normal();
    m += x;
    v += x * x;
  }
  CHECK(std::abs(m / 1e5) < 0.02);
  CHECK(v / 1e5 == Approx(1.0).epsilon(0.02));
}

TEST_CASE("Delay line returns the sample of k - d", "[bridge][sensors]") {
  DelayLine<int, 8> d(3);
  int out = -1;
  for (int k = 0; k < 20; ++k) {
    d.push(k);
    if (k < 3) {
      CHECK_FALSE(d.delayed(out));
    } else {
      REQUIRE(d.delayed(out));
      CHECK(out == k - 3);
    }
  }
}
