// Synthetic end-to-end check of the estimator core (stand-in for the sim-log acceptance): the
// robot's kinematics evaluated analytically along a rectangle-like trajectory at 1.41 m/s and
// 12.44 m/s^2, encoder and IMU samples with the bench's specs, the estimator run on them, and
// NRMSE / SNR of the EKF, the UKF and the numerical baseline.
#include <cstdio>

#include <catch2/catch.hpp>

#include "estimator_synth.h"
#include "filter_convergence.h"

using namespace reflex::core;

namespace {

struct Case {
  const char* name;
  bool bias_states;
  bool spec_bias;
  int delay;
};

synth::Run run_case(const Case& c, EstimatorConfig cfg = {}) {
  const RobotConfig robot = RobotConfig::imes_bench();
  cfg.ekf.bias_states = c.bias_states;
  cfg.imu_delay_ms = c.delay;
  Estimator est(robot, cfg);
  synth::SensorSpec spec = c.spec_bias ? synth::SensorSpec::spec_bias() : synth::SensorSpec{};
  spec.imu_delay_samples = c.delay;
  return synth::simulate(est, robot, spec, 3.2);
}

void print(const char* what, const synth::Figures& f) {
  std::printf("  %-28s NRMSE x %.4f y %.4f phi %.4f | SNR x %5.1f y %5.1f phi %5.1f dB\n", what,
              f.nrmse[0], f.nrmse[1], f.nrmse[2], f.snr_db[0], f.snr_db[1], f.snr_db[2]);
}

}  // namespace

TEST_CASE("synthetic rectangle: trajectory reaches the paper's speed and acceleration") {
  synth::Rectangle r;
  double vmax = 0, amax = 0;
  for (int k = 0; k < 3000; ++k) {
    const auto s = r.at(k * 1e-3);
    vmax = std::max(vmax, s.xd.head<2>().norm());
    amax = std::max(amax, s.xdd.head<2>().norm());
  }
  CHECK(vmax == Approx(1.41).epsilon(0.02));
  CHECK(amax == Approx(12.44).epsilon(0.02));
}

TEST_CASE("synthetic rectangle: EKF meets the paper's figures, numeric baseline does not") {
  const Case cases[] = {
      {"paper EKF, no bias, delay 0", false, false, 0},
      {"paper EKF, spec bias, delay 0", false, true, 0},
      {"bias states, no bias, delay 0", true, false, 0},
      {"bias states, spec bias, delay 0", true, true, 0},
      {"paper EKF, no bias, delay 3", false, false, 3},
      {"paper EKF, spec bias, delay 3", false, true, 3},
      {"bias states, no bias, delay 3", true, false, 3},
      {"bias states, spec bias, delay 3", true, true, 3},
  };
  synth::Figures ekf[8], num[8];
  for (int i = 0; i < 8; ++i) {
    const synth::Run run = run_case(cases[i]);
    ekf[i] = synth::figures(run, false);
    num[i] = synth::figures(run, true);
    std::printf("%s\n", cases[i].name);
    print("EKF", ekf[i]);
    print("numeric baseline (20 Hz)", num[i]);
  }
  // The paper's acceptance (Fig. 4) with the paper's filter on unbiased data.
  for (int a = 0; a < 2; ++a) {
    CHECK(ekf[0].nrmse[a] < 0.012);
    CHECK(ekf[0].snr_db[a] >= 25.0);
    // The baseline is far worse (paper: 0.09 / 8 dB).
    CHECK(num[0].nrmse[a] > 3.0 * ekf[0].nrmse[a]);
    CHECK(num[0].snr_db[a] < ekf[0].snr_db[a] - 10.0);
    // IMU 3 ms late: the newest 3 ms are extrapolated; still far better than the baseline.
    CHECK(ekf[4].nrmse[a] < 0.02);
    CHECK(ekf[4].nrmse[a] < 0.5 * num[4].nrmse[a]);
  }
}

TEST_CASE("synthetic rectangle: bias-state profile removes the spec bias") {
  // config/estimator.yaml, the default
  EstimatorConfig cfg;
  cfg.ekf = test::bias_profile();
  const Case on{"bias profile, spec bias, delay 0", true, true, 0};
  const Case on3{"bias profile, spec bias, delay 3", true, true, 3};
  const Case off{"bias profile without bias states, spec bias", false, true, 0};
  const synth::Figures f_on = synth::figures(run_case(on, cfg), false);
  const synth::Figures f_on3 = synth::figures(run_case(on3, cfg), false);
  const synth::Figures f_off = synth::figures(run_case(off, cfg), false);
  std::printf("%s\n", on.name);
  print("EKF", f_on);
  std::printf("%s\n", on3.name);
  print("EKF", f_on3);
  std::printf("%s\n", off.name);
  print("EKF", f_off);
  for (int a = 0; a < 2; ++a) {
    CHECK(f_on.nrmse[a] < 0.003);         // as good as unbiased data (0.0016)
    CHECK(f_off.nrmse[a] > 3 * f_on.nrmse[a]);
    CHECK(f_on3.nrmse[a] < 0.02);
  }
}

TEST_CASE("synthetic rectangle: UKF beside the EKF, paper filter and bias profile, three seeds") {
  // Same data for both filters (one seed, one noise draw). Bias profile: the UKF matches the EKF
  // (the prior is narrow, the output model nearly linear over it). Paper filter: the UKF is in
  // the paper's accuracy class but behind the EKF: its sigma points take the paper's Q at its
  // word (yaw variance 0.01 rad^2 and velocity 10 (rad/s)^2 added per sample, far above the real
  // errors), so the predicted accelerometer mean carries E[cos phi] and (var w) p terms the
  // data do not have; the EKF drops them.
  EstimatorConfig bias_cfg;
  bias_cfg.ekf = test::bias_profile();
  const RobotConfig robot = RobotConfig::imes_bench();
  auto figs = [&](EstimatorConfig cfg, bool bias_states, FilterKind kind, bool spec_bias, unsigned seed) {
    cfg.ekf.bias_states = bias_states;
    cfg.ekf.kind = kind;
    Estimator est(robot, cfg);
    synth::SensorSpec spec = spec_bias ? synth::SensorSpec::spec_bias() : synth::SensorSpec{};
    spec.seed = seed;
    const synth::Figures f = synth::figures(synth::simulate(est, robot, spec, 3.2), false);
    CHECK(est.counters().ekf_rejected == 0);
    return f;
  };
  for (unsigned seed : {1u, 2u, 3u}) {
    const synth::Figures pe = figs({}, false, FilterKind::kEkf, false, seed);
    const synth::Figures pu = figs({}, false, FilterKind::kUkf, false, seed);
    const synth::Figures be = figs(bias_cfg, true, FilterKind::kEkf, true, seed);
    const synth::Figures bu = figs(bias_cfg, true, FilterKind::kUkf, true, seed);
    std::printf("seed %u\n", seed);
    print("paper EKF, no bias", pe);
    print("paper UKF, no bias", pu);
    print("bias profile EKF, spec bias", be);
    print("bias profile UKF, spec bias", bu);
    for (int a = 0; a < 2; ++a) {
      CHECK(pu.nrmse[a] < 0.012);
      CHECK(pu.snr_db[a] >= 25.0);
      CHECK(pu.nrmse[a] < 3.0 * pe.nrmse[a]);
      CHECK(pu.nrmse[a] > 1.5 * pe.nrmse[a]);  // the estimator does run the UKF (0.0032 vs 0.0016)
      CHECK(bu.nrmse[a] < 0.003);
      CHECK(bu.snr_db[a] >= 35.0);
      CHECK(std::abs(bu.nrmse[a] - be.nrmse[a]) < 0.05 * be.nrmse[a]);
    }
  }
}
