// bench-estimator: per-sample cost of the estimator's 1 kHz path (FK + differential kinematics
// + filter step + baseline), median and p99 in microseconds, for the paper's filter, the
// variants, and the UKF beside the EKF (goal: <= 20 us median). Inputs are pre-generated synthetic samples (tests/support/estimator_synth.h).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "estimator_synth.h"
#include "reflex/service/cli.h"

using namespace reflex::core;

namespace {

using Inputs = synth::Inputs;

// The machine is shared: each configuration runs `kRepeats` times; reported are the lowest of
// the per-run medians (least disturbed run) and the median/p99 over all samples.
constexpr int kRepeats = 5;

void report(const char* name, std::vector<double>& all, const std::vector<double>& medians) {
  std::sort(all.begin(), all.end());
  std::printf("%-54s median %6.2f us (best run %6.2f)   p99 %6.2f us\n", name, all[all.size() / 2],
              *std::min_element(medians.begin(), medians.end()), all[all.size() * 99 / 100]);
}

double median_of(std::vector<double> t) {
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

// obs_after: the service's order, the observability test after the estimate is sent (untimed:
// the answer's path); otherwise process_joints runs the previous sample's due test first.
void bench(const char* name, const RobotConfig& robot, const Inputs& in, EstimatorConfig cfg,
           int delay, bool obs_after = false) {
  std::vector<double> all, medians;
  for (int r = 0; r < kRepeats; ++r) {
    Estimator est(robot, cfg);
    StateEstimate out;
    std::vector<double> t;
    t.reserve(in.js.size());
    for (size_t k = 0; k < in.js.size(); ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      if (static_cast<int>(k) >= delay) est.add_imu(in.im[k - delay]);
      est.process_joints(in.js[k], out);
      const auto t1 = std::chrono::steady_clock::now();
      if (obs_after) est.evaluate_observability();
      if (k >= 100) t.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
    medians.push_back(median_of(t));
    all.insert(all.end(), t.begin(), t.end());
  }
  report(name, all, medians);
}

// One filter step alone (predict + pose/IMU update), on the estimator's measurements of the
// rectangle: the filter's share of the per-sample cost, EKF against UKF.
template <class F>
void bench_filter(const char* name, const RobotConfig& robot, const Inputs& in, EkfConfig cfg) {
  const F f(cfg, robot.imu, robot.dynamics.gravity_mps2);
  const Model model(robot);
  std::vector<EkfMeasurement> meas(in.js.size());
  Vec3 x = robot.home_x;
  for (size_t k = 0; k < in.js.size(); ++k) {
    model.forward_kinematics(in.js[k].q_a_rad, x);
    meas[k].has_pose = meas[k].has_imu = true;
    meas[k].x_E = x;
    meas[k].omega_S_radps = in.im[k].omega_S_radps;
    meas[k].f_S_mps2 = in.im[k].f_S_mps2;
  }
  std::vector<double> all, medians;
  for (int r = 0; r < kRepeats; ++r) {
    typename F::State st;
    f.init(meas[0].x_E, Vec3::Zero(), st);
    std::vector<double> t;
    t.reserve(meas.size());
    for (size_t k = 1; k < meas.size(); ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      f.predict(st);
      f.update(st, meas[k]);
      const auto t1 = std::chrono::steady_clock::now();
      if (k >= 100) t.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
    medians.push_back(median_of(t));
    all.insert(all.end(), t.begin(), t.end());
  }
  report(name, all, medians);
}

}  // namespace

int main(int argc, char** argv) {
  reflex::cli::Parser("bench-estimator",
                      "The estimator's per-sample cost on its 1 kHz path (forward kinematics, differential kinematics,\n"
                      "filter step, baseline) on pre-generated synthetic samples, no LCM: the paper's EKF, its\n"
                      "variants (observability period, IMU delay, bias states, covariance form) and the UKF beside it,\n"
                      "5 runs each. Prints median (best run) and p99 in us (goal: median <= 20 us).")
      .parse_or_exit(argc, argv);
  const RobotConfig robot = RobotConfig::imes_bench();
  const Inputs in = synth::noise_free_inputs(robot, 6000);
  {
    // Kinematics alone: FK (Newton, seeded) + kinematics + solve for xd.
    const Model model(robot);
    Workspace ws;
    std::vector<double> all, medians;
    for (int r = 0; r < kRepeats; ++r) {
      Vec3 x = robot.home_x;
      std::vector<double> t;
      for (size_t k = 0; k < in.js.size(); ++k) {
        const auto t0 = std::chrono::steady_clock::now();
        model.forward_kinematics(in.js[k].q_a_rad, x);
        model.kinematics(x, ws.xd, ws);
        ws.xd = ws.lu_J_qa_x.solve(in.js[k].qd_a_radps);
        const auto t1 = std::chrono::steady_clock::now();
        if (k >= 100) t.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      }
      medians.push_back(median_of(t));
      all.insert(all.end(), t.begin(), t.end());
    }
    report("FK + differential kinematics only", all, medians);
  }
  EstimatorConfig paper;
  bench("estimator, paper EKF (9 states), delay 0", robot, in, paper, 0);
  EstimatorConfig obs1 = paper;
  obs1.ekf.observability_period = 1;
  bench("  same, observability every sample", robot, in, obs1, 0);
  EstimatorConfig obs_off = paper;
  obs_off.ekf.observability_period = 1000000;
  bench("  same, observability never (after the first)", robot, in, obs_off, 0);
  bench("estimator, paper EKF, IMU delay 3 (re-filter 4 steps)", robot, in, paper, 3);
  EstimatorConfig bias = paper;
  bias.ekf.bias_states = true;
  bench("estimator, 15 states (bias), delay 0", robot, in, bias, 0);
  bench("estimator, 15 states (bias), IMU delay 3", robot, in, bias, 3);
  bench("  same, delay 0, answer path (observability after the send)", robot, in, bias, 0, true);
  EstimatorConfig bias_obs_off = bias;
  bias_obs_off.ekf.observability_period = 1000000;
  bench("  same, delay 0, observability never", robot, in, bias_obs_off, 0);
  EstimatorConfig ukf = paper;
  ukf.ekf.kind = FilterKind::kUkf;
  bench("estimator, UKF (9 states), delay 0", robot, in, ukf, 0);
  bench("estimator, UKF (9 states), IMU delay 3", robot, in, ukf, 3);
  EstimatorConfig ukf15 = bias;
  ukf15.ekf.kind = FilterKind::kUkf;
  bench("estimator, UKF 15 states (bias), delay 0", robot, in, ukf15, 0);
  bench("estimator, UKF 15 states (bias), IMU delay 3", robot, in, ukf15, 3);
  bench_filter<Ekf<9>>("filter step only: EKF 9 states (predict + update)", robot, in, paper.ekf);
  bench_filter<Ukf<9>>("filter step only: UKF 9 states", robot, in, paper.ekf);
  bench_filter<Ekf<15>>("filter step only: EKF 15 states", robot, in, bias.ekf);
  bench_filter<Ukf<15>>("filter step only: UKF 15 states", robot, in, bias.ekf);
  EstimatorConfig shortform = paper;
  shortform.ekf.joseph_form = false;
  bench("estimator, paper EKF, short covariance update", robot, in, shortform, 0);
  return 0;
}
