#include "reflex/core/sensor_model.h"

#include <cmath>

namespace reflex::core {

std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

double Rng::normal() {
  if (have_spare_) {
    have_spare_ = false;
    return spare_;
  }
  // 1 - uniform() lies in (0, 1]: log is finite.
  const double u1 = 1.0 - uniform();
  const double u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double a = 2.0 * 3.14159265358979323846 * u2;
  spare_ = r * std::sin(a);
  have_spare_ = true;
  return r * std::cos(a);
}

double quantise(double v, double res) { return res > 0.0 ? std::round(v / res) * res : v; }

Vec3 EncoderModel::measure(const Vec3& q_true_rad) {
  Vec3 q;
  for (int i = 0; i < 3; ++i)
    q[i] = quantise(q_true_rad[i] + cfg_.noise_rad * rng_.normal(), cfg_.resolution_rad);
  return q;
}

Vec3 TorqueSensorModel::measure(const Vec3& tau_true_Nm) {
  Vec3 t;
  for (int i = 0; i < 3; ++i)
    t[i] = quantise(tau_true_Nm[i] + cfg_.noise_Nm * rng_.normal(), cfg_.resolution_Nm);
  return t;
}

double ImuNoiseConfig::accel_sigma() const {
  return accel_noise_density * std::sqrt(noise_bandwidth_hz);
}
double ImuNoiseConfig::gyro_sigma() const { return gyro_noise_density * std::sqrt(noise_bandwidth_hz); }

ImuNoiseModel::ImuNoiseModel(const ImuNoiseConfig& cfg, std::uint64_t seed)
    : cfg_(cfg), rng_(seed), s_acc_(cfg.accel_sigma()), s_gyro_(cfg.gyro_sigma()) {
  for (int i = 0; i < 3; ++i) b_acc_[i] = rng_.uniform(-cfg.accel_bias_max, cfg.accel_bias_max);
  for (int i = 0; i < 3; ++i) b_gyro_[i] = rng_.uniform(-cfg.gyro_bias_max, cfg.gyro_bias_max);
}

void ImuNoiseModel::measure(const Vec3& f_S_true, const Vec3& omega_S_true, Vec3& f_S_meas,
                            Vec3& omega_S_meas) {
  for (int i = 0; i < 3; ++i)
    f_S_meas[i] = quantise(f_S_true[i] + b_acc_[i] + s_acc_ * rng_.normal(), cfg_.accel_resolution);
  for (int i = 0; i < 3; ++i)
    omega_S_meas[i] =
        quantise(omega_S_true[i] + b_gyro_[i] + s_gyro_ * rng_.normal(), cfg_.gyro_resolution);
}

}  // namespace reflex::core
