// Sensor models of the bench (docs/testbench.md, "Sensors"): encoders, motor-current torque and the
// platform IMU, each with white noise, bias and quantisation, driven by a seeded RNG so that the
// same seed gives a bit-identical run on any platform (own uniform/normal sampling on top of
// std::mt19937_64, whose output sequence the standard fixes; std::normal_distribution is not).
// The IMU transport delay is a fixed-size ring buffer (no heap in the 1 kHz path).
#pragma once

#include <array>
#include <cstdint>
#include <random>

#include "reflex/core/robot_config.h"

namespace reflex::core {

constexpr double kStandardGravity = 9.80665;  // [m/s^2] for g-denominated specs

// splitmix64 of (seed, stream): independent sub-seeds per sensor, so changing one sensor's
// configuration does not shift another sensor's noise sequence.
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream);

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : eng_(seed) {}
  // [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(eng_() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Standard normal by Box-Muller (both values used).
  double normal();

 private:
  std::mt19937_64 eng_;
  bool have_spare_ = false;
  double spare_ = 0.0;
};

// Rounds v to the nearest multiple of res (res <= 0: unchanged).
double quantise(double v, double res);

struct EncoderConfig {
  double noise_rad = 4e-4 * kDegToRad;        // [rad] white-noise std, >= 0 (ECN1313: 4e-4 deg)
  double resolution_rad = 1.2e-5 * kDegToRad; // [rad] quantisation step, >= 0 (1.2e-5 deg)
};

class EncoderModel {
 public:
  EncoderModel(const EncoderConfig& cfg, std::uint64_t seed) : cfg_(cfg), rng_(seed) {}
  Vec3 measure(const Vec3& q_true_rad);
  const EncoderConfig& config() const { return cfg_; }

 private:
  EncoderConfig cfg_;
  Rng rng_;
};

struct TorqueSensorConfig {
  double noise_Nm = 0.02;     // [Nm] white-noise std of the torque from motor current, >= 0
  double resolution_Nm = 0.0; // [Nm] quantisation step of the drive's current value, >= 0
};

class TorqueSensorModel {
 public:
  TorqueSensorModel(const TorqueSensorConfig& cfg, std::uint64_t seed) : cfg_(cfg), rng_(seed) {}
  Vec3 measure(const Vec3& tau_true_Nm);

 private:
  TorqueSensorConfig cfg_;
  Rng rng_;
};

// BMI160 figures (paper / docs/testbench.md). Discrete noise std = density * sqrt(bandwidth): a sample
// that integrates white noise of one-sided density n over 1/fs has variance n^2 fs/2, hence the
// default bandwidth fs/2 = 500 Hz.
struct ImuNoiseConfig {
  double accel_noise_density = 180e-6 * kStandardGravity;  // [m/s^2/sqrt(Hz)], >= 0
  double gyro_noise_density = 0.007 * kDegToRad;           // [rad/s/sqrt(Hz)], >= 0
  double accel_bias_max = 0.04 * kStandardGravity;         // [m/s^2] bias ~ U(-max, max) per axis and run, >= 0
  double gyro_bias_max = 3.0 * kDegToRad;                  // [rad/s], >= 0
  double accel_resolution = 2.99e-4;                       // [m/s^2] quantisation, >= 0
  double gyro_resolution = 1.91e-3 * kDegToRad;            // [rad/s], >= 0
  double noise_bandwidth_hz = 500.0;                       // [Hz] > 0
  double accel_sigma() const;                              // [m/s^2] per-sample std
  double gyro_sigma() const;                               // [rad/s]
};

class ImuNoiseModel {
 public:
  // Draws the per-run biases from the seed.
  ImuNoiseModel(const ImuNoiseConfig& cfg, std::uint64_t seed);
  void measure(const Vec3& f_S_true, const Vec3& omega_S_true, Vec3& f_S_meas,
               Vec3& omega_S_meas);
  const Vec3& accel_bias() const { return b_acc_; }
  const Vec3& gyro_bias() const { return b_gyro_; }
  const ImuNoiseConfig& config() const { return cfg_; }

 private:
  ImuNoiseConfig cfg_;
  Rng rng_;
  Vec3 b_acc_ = Vec3::Zero();
  Vec3 b_gyro_ = Vec3::Zero();
  double s_acc_ = 0.0, s_gyro_ = 0.0;
};

// Fixed-capacity delay line: push the sample of step k, get the one of step k - delay.
template <class T, int Capacity>
class DelayLine {
 public:
  explicit DelayLine(int delay) : delay_(delay) {}
  static constexpr int capacity() { return Capacity; }
  int delay() const { return delay_; }
  void push(const T& v) {
    buf_[static_cast<std::size_t>(head_ % Capacity)] = v;
    ++head_;
  }
  // The sample pushed `delay` pushes before the newest; false while fewer are stored.
  bool delayed(T& out) const {
    if (head_ <= delay_) return false;
    out = buf_[static_cast<std::size_t>((head_ - 1 - delay_) % Capacity)];
    return true;
  }

 private:
  std::array<T, Capacity> buf_{};
  std::int64_t head_ = 0;
  int delay_ = 0;
};

}  // namespace reflex::core
