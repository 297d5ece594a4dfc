// The simulated bench as one motion: MuJoCo's accelerations (qacc, accelerometer, gyro) against
// the sampled platform pose they integrate to.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <vector>

#include "bridge.h"
#include "reflex/config/robot_yaml.h"

using namespace reflex;
using namespace reflex::bridge;
using core::Vec3;

namespace {

std::string repo(const std::string& p) { return std::string(REFLEX_SOURCE_DIR) + "/" + p; }

// The contact-free rectangle (1.41 m/s, 12.44 m/s^2) in closed loop, every sample's truth.
std::vector<SampleTruth> run_rectangle(const std::vector<std::string>& sets) {
  const core::RobotConfig robot = config::load_robot(repo("config/robots/imes_bench_sim.yaml"));
  const ScenarioConfig sc = load_scenario(repo("config/scenarios/contact_free_rectangle.yaml"), sets);
  const core::Model model(simulated_model_config(robot));
  auto traj = make_trajectory(sc, model);
  core::Controller ctrl(model, sc.controller);
  Sim sim(robot, sc.sim, sc.obstacle, traj->start());
  std::vector<SampleTruth> tr(static_cast<std::size_t>(traj->duration() * 1000));
  core::Workspace ws;
  core::TrajectorySample ref;
  for (std::size_t k = 0; k < tr.size(); ++k) {
    Vec3 x, xd, tau;
    sim.platform_state(x, xd);
    traj->eval(k * 1e-3, ref);
    ctrl.compute(x, xd, ref, ws, tau);
    sim.step(tau, tr[k]);
  }
  return tr;
}

struct Agreement {
  double rms = 0, max = 0;   // of dd(x) - a
  double gain = 0, lead_s = 0;  // least squares: dd(x) - a = gain a - lead jerk(a)
};

// Central second difference of the sampled pose against an acceleration sequence a (component c).
Agreement compare(const std::vector<SampleTruth>& tr, int c, Vec3 SampleTruth::*a) {
  const double T = 1e-3;
  const long n = static_cast<long>(tr.size()) - 2;
  Eigen::MatrixXd A(n, 2);
  Eigen::VectorXd r(n);
  for (long i = 0; i < n; ++i) {
    const long k = i + 1;
    const double dd = (tr[k + 1].x[c] - 2 * tr[k].x[c] + tr[k - 1].x[c]) / (T * T);
    r[i] = dd - (tr[k].*a)[c];
    A(i, 0) = (tr[k].*a)[c];
    A(i, 1) = -((tr[k + 1].*a)[c] - (tr[k - 1].*a)[c]) / (2 * T);
  }
  const Eigen::Vector2d g = A.colPivHouseholderQr().solve(r);
  Agreement s;
  s.rms = std::sqrt(r.squaredNorm() / n);
  s.max = r.cwiseAbs().maxCoeff();
  s.gain = g[0];
  s.lead_s = g[1];
  return s;
}

}  // namespace

TEST_CASE("MuJoCo's qacc is the acceleration its Euler step integrates", "[bridge][motion]") {
  // One substep per sample: phi = beta_1 + q_13 is linear in qpos, so semi-implicit Euler gives
  // phi_{k+1} - 2 phi_k + phi_{k-1} = T^2 qacc_phi,k exactly. Joint damping in MuJoCo 2.2 would
  // break this (integrated implicitly, reported explicitly): the bridge applies friction itself.
  const std::string cm = GENERATE(as<std::string>{}, "tanh", "frictionloss");
  const auto tr = run_rectangle({"sim.substeps=1", "sim.eq_timeconst_s=0.002",
                                 "sim.friction_timeconst_s=0.002", "sim.coulomb_model=" + cm});
  const Agreement phi = compare(tr, 2, &SampleTruth::xdd);
  std::printf("[motion %s, 1 substep] phi: rms |dd(phi) - qacc_phi| %.3g rad/s^2, max %.3g\n",
              cm.c_str(), phi.rms, phi.max);
  CHECK(phi.max < 1e-6);  // rounding of the second difference: 3.5e-9 measured
}

TEST_CASE("The IMU sample and the sampled pose are one motion", "[bridge][motion]") {
  // The torque is held over each 1 ms sample: the acceleration jumps at every t_k and drifts
  // within the sample (phi: ~0.08 rad/s^2 per sample on the rectangle, undone by the next
  // torque). MuJoCo's instantaneous value at t_k (SampleTruth::xdd, the eq. (1) acceleration of
  // tau_k) samples that ripple at one phase; the pose's second difference sees its mean. The
  // IMU's window mean (xdd_mean, what f_S and omega_S are averaged over) must match the pose:
  // no gain, no lead, residual from the O(T^2) kinematics only.
  const int substeps = GENERATE(4, 5);
  const auto tr = run_rectangle({"sim.substeps=" + std::to_string(substeps)});
  for (int c = 0; c < 3; ++c) {
    INFO("component " << c << ", " << substeps << " substeps");
    const Agreement inst = compare(tr, c, &SampleTruth::xdd);
    const Agreement mean = compare(tr, c, &SampleTruth::xdd_mean);
    std::printf("[motion, %d substeps] %s: dd(x) - xdd at t_k: rms %.3g, gain %+.3f %%, lead %.3f "
                "ms; dd(x) - IMU window mean: rms %.3g, max %.3g, gain %+.4f %%, lead %.4f ms\n",
                substeps, c == 2 ? "phi [rad/s^2]" : (c ? "y [m/s^2]" : "x [m/s^2]"), inst.rms,
                100 * inst.gain, 1e3 * inst.lead_s, mean.rms, mean.max, 100 * mean.gain,
                1e3 * mean.lead_s);
    // Measured (4 substeps): x/y rms 0.0020/0.0016 m/s^2, phi 0.0006 rad/s^2; gain <= 0.002 %,
    // lead <= 0.004 ms. The instantaneous value leads by 0.38-0.43 ms (phi gain +0.56 %).
    CHECK(mean.rms < (c == 2 ? 0.002 : 0.005));
    CHECK(std::abs(mean.gain) < 1e-4);
    CHECK(std::abs(mean.lead_s) < 2e-5);
    CHECK(inst.lead_s > 3e-4);  // the ripple is real: the check above can tell the difference
  }
}
