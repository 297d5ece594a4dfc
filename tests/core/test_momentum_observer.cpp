#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "reflex/core/momentum_observer.h"
#include "detector_synth.h"

using namespace reflex::core;

namespace {
// Runs one observer over n samples at dt with F_ext stepping on at step_k; returns estimates.
std::vector<Vec3> run(double k, bool moving, const Vec3& F, int step_k, int n, double dt = 1e-3) {
  const Model model(RobotConfig::imes_bench());
  Workspace ws;
  MomentumObserver mo(k);
  std::vector<Vec3> out;
  for (int i = 0; i < n; ++i) {
    const double t = i * dt;
    synth::State s = moving ? synth::traj(t) : synth::State{Vec3(0.02, -0.01, 0.05), Vec3::Zero(), Vec3::Zero()};
    const Vec3 Fe = i >= step_k ? F : Vec3::Zero();
    const Vec3 tau = synth::motor_torque(model, ws, s, Fe);
    out.push_back(mo.step(t, ws, model.motor_wrench(ws, tau)));
  }
  return out;
}
}  // namespace

TEST_CASE("MO: first-order response to a force step, time constant 1/k within 1 % (eq. 4)", "[mo]") {
  const Vec3 F(25.0, -10.0, 1.2);
  for (double k : {20.0, 100.0, 135.0, 200.0, 500.0}) {
    CAPTURE(k);
    const int step_k = 10;
    const int n = step_k + static_cast<int>(std::ceil(6.0 / k / 1e-3)) + 5;
    const auto r = run(k, false, F, step_k, n);
    for (int i = 0; i < step_k; ++i) REQUIRE(r[i].norm() < 1e-9);
    // e_k = F - r_k decays as exp(-k t): tau from the log-ratio of successive errors.
    for (int i = step_k + 1; i + 1 < n; ++i) {
      for (int a = 0; a < 3; ++a) {
        const double e0 = F[a] - r[i][a], e1 = F[a] - r[i + 1][a];
        if (std::abs(e1) < 1e-6 * std::abs(F[a])) continue;
        const double tau = -1e-3 / std::log(e1 / e0);
        REQUIRE(tau == Approx(1.0 / k).epsilon(0.01));
      }
    }
    // 63.2 % of the step is reached one time constant after the step (half-sample trapezoid
    // start: the step acts from half a sample before step_k on).
    const double t63 = (1.0 / k) - 0.5e-3;
    int i63 = step_k;
    while (std::abs(r[i63][0]) < (1.0 - std::exp(-1.0)) * std::abs(F[0])) ++i63;
    REQUIRE((i63 - step_k) * 1e-3 >= t63 - 1e-3);
    REQUIRE((i63 - step_k) * 1e-3 <= t63 + 1e-3);
    REQUIRE((r.back() - F).norm() < 0.01 * F.norm());
  }
}

TEST_CASE("MO: on a moving robot the estimate follows eq. (4) and converges to F_ext", "[mo]") {
  const Vec3 F(25.0, -10.0, 1.2);
  for (double k : {20.0, 135.0, 500.0}) {
    CAPTURE(k);
    const int step_k = 200;
    const int n = step_k + static_cast<int>(8.0 / k / 1e-3) + 1;
    const auto r = run(k, true, F, step_k, n);
    // Contact-free motion: the model-consistent observer stays near zero.
    for (int i = 2; i < step_k; ++i) REQUIRE(r[i].norm() < 0.05);
    // Time constant by least squares of log|F_x - r_x| over 0.5..3 time constants.
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    int m = 0;
    for (int i = step_k + 1; i < n; ++i) {
      const double t = (i - step_k) * 1e-3;
      if (t < 0.5 / k || t > 3.0 / k) continue;
      const double y = std::log(std::abs(F[0] - r[i][0]));
      sx += t; sy += y; sxx += t * t; sxy += t * y; ++m;
    }
    if (m >= 3) {
      const double slope = (m * sxy - sx * sy) / (m * sxx - sx * sx);
      REQUIRE(-1.0 / slope == Approx(1.0 / k).epsilon(0.01));
    }
    REQUIRE((r.back() - F).norm() < 0.01 * F.norm());
  }
}

TEST_CASE("MO: a large sample gap restarts the observer", "[mo]") {
  const Model model(RobotConfig::imes_bench());
  Workspace ws;
  MomentumObserver mo(135.0, 0.05);
  const synth::State s{Vec3(0.0, 0.0, 0.0), Vec3::Zero(), Vec3::Zero()};
  const Vec3 tau = synth::motor_torque(model, ws, s, Vec3(20.0, 0.0, 0.0));
  for (int i = 0; i < 100; ++i) mo.step(i * 1e-3, ws, model.motor_wrench(ws, tau));
  REQUIRE(mo.estimate()[0] > 19.0);
  REQUIRE(mo.step(0.099 + 0.2, ws, model.motor_wrench(ws, tau)).norm() == 0.0);
  REQUIRE(mo.step(0.299 + 0.001, ws, model.motor_wrench(ws, tau))[0] > 0.0);
}
