// Numerical baseline of paper IV-C: the forward-kinematics pose differentiated twice, then a
// causal low-pass (2nd-order Butterworth, bilinear transform with pre-warping).
#pragma once

#include <cstdint>

#include "reflex/core/robot_config.h"

namespace reflex::core {

struct NumericDiffConfig {
  double cutoff_hz = 20.0;       // [Hz] low-pass cut-off (paper: 20), 0 < f < 0.5 / sample_time
  double sample_time_s = 1e-3;   // [s] nominal sample time the filter is designed for, > 0
};

// Direct-form II transposed biquad on three channels; coefficients from a 2nd-order Butterworth.
class Butterworth2 {
 public:
  Butterworth2() = default;
  Butterworth2(double cutoff_hz, double sample_time_s);
  // Starts in steady state at u (output = u).
  void reset(const Vec3& u);
  Vec3 step(const Vec3& u);
  // Coefficients b0 b1 b2, a1 a2 (a0 = 1), for tests.
  double b[3] = {1.0, 0.0, 0.0};
  double a[2] = {0.0, 0.0};

 private:
  Vec3 z1_ = Vec3::Zero(), z2_ = Vec3::Zero();
};

// xdd_k = LP( second difference of x ), non-uniform second difference over seq gaps.
class NumericAccel {
 public:
  explicit NumericAccel(const NumericDiffConfig& cfg = {});
  void reset();
  // x: pose at sample time utime_us (strictly increasing). Returns the filtered acceleration
  // (zero until three poses have been seen).
  Vec3 step(const Vec3& x, std::int64_t utime_us);
  bool ready() const { return n_ >= 3; }

 private:
  Butterworth2 lp_;
  Vec3 x1_ = Vec3::Zero(), x2_ = Vec3::Zero();  // previous two poses
  std::int64_t t1_ = 0, t2_ = 0;
  int n_ = 0;
  Vec3 y_ = Vec3::Zero();
};

}  // namespace reflex::core
