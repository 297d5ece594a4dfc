// No heap allocation in the per-sample path: global operator new is replaced by a counting one,
// and the counter is read around add_imu + process_joints after warm-up, for the paper's filter
// and the 15-state one, EKF and UKF, with a 3-sample IMU delay (re-filtering) and observability
// every sample; and around the UKF's own predict / update.
#include <catch2/catch.hpp>

#include "alloc_counter.h"
#include "reflex/core/ukf.h"
#include "estimator_synth.h"
#include "filter_convergence.h"

using namespace reflex::core;

TEST_CASE("counting operator new works (the check can fail)") {
  CHECK(reflex::test::allocations_of_a_new_vector() >= 2);
}

TEST_CASE("no heap allocation per sample in the estimator") {
  for (int v = 0; v < 4; ++v) {
    const bool bias = v % 2;
    const RobotConfig robot = RobotConfig::imes_bench();
    EstimatorConfig cfg;
    cfg.ekf.bias_states = bias;
    cfg.ekf.kind = v < 2 ? FilterKind::kEkf : FilterKind::kUkf;
    cfg.ekf.observability_period = 1;
    Estimator est(robot, cfg);
    synth::SensorSpec spec;
    spec.imu_delay_samples = 3;
    // Pre-generate the inputs (allocates), then count only inside the per-sample calls.
    Estimator gen(robot, cfg);
    const synth::Run warm = synth::simulate(gen, robot, spec, 0.05);
    (void)warm;
    const synth::Inputs in = synth::noise_free_inputs(robot, 600);
    const std::vector<JointSample>& js = in.js;
    const std::vector<ImuSample>& im = in.im;
    StateEstimate out;
    long allocs = 0;
    for (int k = 0; k < 600; ++k) {
      const long before = reflex::test::allocations();
      if (k >= 3) est.add_imu(im[k - 3]);
      est.process_joints(js[k], out);
      allocs += reflex::test::allocations() - before;
    }
    INFO("bias states " << bias << " kind " << filter_kind_name(cfg.ekf.kind));
    CHECK(allocs == 0);
    CHECK(est.counters().refilter_steps > 0);
  }
}

template <int NX>
long ukf_allocs() {
  Ukf<NX> ukf({}, RobotConfig::imes_bench().imu, Vec3(0, 0, -9.81));
  FilterState<NX> st;
  ukf.init(Vec3(0.1, 0.0, 0.1), Vec3(0.2, 0.1, 0.3), st);
  const EkfMeasurement m = test::pose_and_imu(Vec3(0.1, 0.0, 0.1), Vec3(0, 0, 0.3), Vec3(0.5, 0.2, 9.8));
  EkfMeasurement pose = m, imu = m;
  pose.has_imu = false;
  imu.has_pose = false;
  const long before = reflex::test::allocations();
  for (int k = 0; k < 100; ++k) {
    ukf.predict(st, 1 + k % 3);
    ukf.update(st, k % 3 == 0 ? m : k % 3 == 1 ? pose : imu);
  }
  return reflex::test::allocations() - before;
}

TEST_CASE("no heap allocation in the UKF's predict and update (9 and 15 states, every row subset)") {
  CHECK(ukf_allocs<9>() == 0);
  CHECK(ukf_allocs<15>() == 0);
}
