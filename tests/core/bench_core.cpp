// Benchmark (not a test): per-sample model work of the 1 kHz path — FK from the previous
// solution, all Jacobians and derivatives, M_x, c_x, friction — along a moving trajectory.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "reflex/core/model.h"
#include "reflex/service/cli.h"

using namespace reflex::core;

int main(int argc, char** argv) {
  reflex::cli::Parser("bench-core",
                      "The model's per-sample work of the 1 kHz path (no LCM): forward kinematics from the previous\n"
                      "solution, every Jacobian and derivative, M_x, c_x and friction, over 200000 samples along a\n"
                      "moving trajectory (a 0.2 m circle with a rocking platform). Prints median / p99 / max in ns\n"
                      "(goal: median <= 5000 ns).")
      .parse_or_exit(argc, argv);
  const Model m(RobotConfig::imes_bench());
  Workspace ws;
  const int n = 200000;
  std::vector<Vec3> qa(n);
  Vec9 q;
  for (int k = 0; k < n; ++k) {  // circle of 0.2 m at 1 Hz with a rocking platform
    const double t = k * 1e-3;
    const Vec3 x(0.2 * std::cos(2 * M_PI * t), 0.2 * std::sin(2 * M_PI * t), 0.3 * std::sin(2 * M_PI * 0.5 * t));
    m.inverse_kinematics(x, q);
    qa[k] = Vec3(q[0], q[3], q[6]);
  }
  Vec3 x(0.2, 0.0, 0.0);
  std::vector<double> ns(n);
  double sink = 0;
  for (int k = 0; k < n; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    m.forward_kinematics(qa[k], x);
    m.kinematics(x, Vec3(0.1, 0.2, 0.3), ws);
    m.dynamics(ws);
    sink += ws.c_x[0] + ws.F_fr_x[1] + ws.M_x(2, 2);
    const auto t1 = std::chrono::steady_clock::now();
    ns[k] = std::chrono::duration<double, std::nano>(t1 - t0).count();
  }
  std::sort(ns.begin(), ns.end());
  std::printf("bench-core: per-sample model (FK from previous + Jacobians + M_x, c_x, F_fr) over %d samples\n", n);
  std::printf("  median %.0f ns   p99 %.0f ns   max %.0f ns   (goal <= 5000 ns)   [sink %g]\n",
              ns[n / 2], ns[n * 99 / 100], ns[n - 1], sink);
  return 0;
}
