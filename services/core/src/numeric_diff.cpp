// Numerical baseline (paper IV-C). See numeric_diff.h.
#include "reflex/core/numeric_diff.h"

#include <cmath>

namespace reflex::core {

Butterworth2::Butterworth2(double cutoff_hz, double sample_time_s) {
  // Bilinear transform of H(s) = wc^2 / (s^2 + sqrt2 wc s + wc^2) with pre-warped wc.
  const double K = std::tan(3.14159265358979323846 * cutoff_hz * sample_time_s);
  const double r2 = std::sqrt(2.0);
  const double norm = 1.0 / (1.0 + r2 * K + K * K);
  b[0] = K * K * norm;
  b[1] = 2.0 * b[0];
  b[2] = b[0];
  a[0] = 2.0 * (K * K - 1.0) * norm;
  a[1] = (1.0 - r2 * K + K * K) * norm;
}

void Butterworth2::reset(const Vec3& u) {
  // Steady state of the transposed direct form for constant input u (DC gain 1).
  z2_ = (b[2] - a[1]) * u;
  z1_ = (b[1] - a[0]) * u + z2_;
}

Vec3 Butterworth2::step(const Vec3& u) {
  const Vec3 y = b[0] * u + z1_;
  z1_ = b[1] * u - a[0] * y + z2_;
  z2_ = b[2] * u - a[1] * y;
  return y;
}

NumericAccel::NumericAccel(const NumericDiffConfig& cfg) : lp_(cfg.cutoff_hz, cfg.sample_time_s) {}

void NumericAccel::reset() {
  n_ = 0;
  y_.setZero();
}

Vec3 NumericAccel::step(const Vec3& x, std::int64_t utime_us) {
  if (n_ >= 2) {
    const double h1 = 1e-6 * static_cast<double>(utime_us - t1_);
    const double h2 = 1e-6 * static_cast<double>(t1_ - t2_);
    const Vec3 raw = 2.0 * ((x - x1_) / h1 - (x1_ - x2_) / h2) / (h1 + h2);
    // The filter starts from rest (zero state): starting in steady state at the first raw
    // value would hold its noise (~1e2 m/s^2 from 1e-5 m pose noise) for tens of samples.
    if (n_ == 2) lp_.reset(Vec3::Zero());
    y_ = lp_.step(raw);
  }
  x2_ = x1_;
  t2_ = t1_;
  x1_ = x;
  t1_ = utime_us;
  if (n_ < 3) ++n_;
  return y_;
}

}  // namespace reflex::core
