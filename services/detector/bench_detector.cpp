// bench-detector: median time of one detector step (kinematics, dynamics, both direct methods,
// the five-gain MO bank, thresholds, episodes) on a moving synthetic trajectory. Goal <= 5 us.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "reflex/core/detector.h"
#include "reflex/service/cli.h"

int main(int argc, char** argv) {
  reflex::cli::Parser("bench-detector",
                      "One detector step (kinematics, dynamics, both direct methods, the five-gain momentum-observer\n"
                      "bank, thresholds, episodes) on a moving synthetic trajectory, 20000 samples, no LCM. Prints\n"
                      "median / p99 / max in us (goal: median <= 5 us); exits 1 if a sample is rejected.")
      .parse_or_exit(argc, argv);
  using namespace reflex::core;
  const Model model(RobotConfig::imes_bench());
  DetectorConfig cfg;  // default bank: direct_ekf, direct_numeric, mo_k20 .. mo_k500
  Detector det(model, cfg);
  DetectorOutput out;
  DetectorInput in;
  const int n = 20000;
  std::vector<double> us(n);
  double sink = 0.0;
  int n_ok = 0;
  for (int k = 0; k < n; ++k) {
    const double t = 1e-3 * k, w = 2.0 * 3.14159265358979 * 0.7;
    in.utime_us = 1000 * static_cast<std::int64_t>(k);
    in.x_E = Vec3(0.08 * std::sin(w * t), 0.06 * std::cos(w * t), 0.1 * std::sin(0.5 * w * t));
    in.xd_E = Vec3(0.08 * w * std::cos(w * t), -0.06 * w * std::sin(w * t),
                   0.05 * w * std::cos(0.5 * w * t));
    in.xdd_ekf = Vec3(-0.08 * w * w * std::sin(w * t), -0.06 * w * w * std::cos(w * t), 0.0);
    in.xdd_numeric = in.xdd_ekf;
    in.tau_m_Nm = Vec3(0.5 * std::sin(t), -0.3, 0.2);
    const auto t0 = std::chrono::steady_clock::now();
    const DetectorStatus st = det.step(in, out);
    const auto t1 = std::chrono::steady_clock::now();
    us[k] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    sink += out.m[0].wrench[0];
    n_ok += st == DetectorStatus::kOk;
  }
  std::sort(us.begin(), us.end());
  std::printf("bench-detector: %d methods (direct_ekf, direct_numeric, %zu MO gains), %d samples"
              " (%d evaluated, the rest rejected)\n",
              det.num_methods(), cfg.mo_gains_per_s.size(), n, n_ok);
  if (n_ok != n) return 1;
  std::printf("detector step: median %.3f us, p99 %.3f us, max %.3f us (goal <= 5 us)  [%g]\n",
              us[n / 2], us[n * 99 / 100], us[n - 1], sink * 0.0);
  return 0;
}
