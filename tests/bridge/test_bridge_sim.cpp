// In-process tests of the simulated bench: the generated MJCF against the robot file and the
// core model, model consistency (core inverse dynamics vs simulated torques), loop closure, and
// MuJoCo's IMU against the measurement model of eqs. (8)-(9).
#include <mujoco/mujoco.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "bridge.h"
#include "closed_loop.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/core/imu_model.h"

using namespace reflex;
using namespace reflex::bridge;
using core::Vec3;
using core::Vec9;

namespace {

std::string repo(const std::string& p) { return std::string(REFLEX_SOURCE_DIR) + "/" + p; }

core::RobotConfig sim_robot() { return config::load_robot(repo("config/robots/imes_bench_sim.yaml")); }

ScenarioConfig scenario(const std::string& name, const std::vector<std::string>& sets = {}) {
  return load_scenario(repo("config/scenarios/" + name + ".yaml"), sets);
}

// The sim robot's closed loop (closed_loop.h).
struct Loop : test::ClosedLoop {
  explicit Loop(const ScenarioConfig& s) : ClosedLoop(sim_robot(), s) {}
};

}  // namespace

TEST_CASE("MJCF bodies sit where the core model puts them", "[bridge][mjcf]") {
  const core::RobotConfig robot = sim_robot();
  const core::Model model(robot);
  ScenarioConfig sc = scenario("contact_free_rectangle");
  Sim sim(robot, sc.sim, sc.obstacle, Vec3(0.0, 0.0, 0.0));
  mjModel* m = sim.mj_model();
  mjData* d = sim.mj_data();
  REQUIRE(m->nq == 7);
  REQUIRE(m->neq == 2);
  for (const Vec3& x : {Vec3(0, 0, 0), Vec3(0.1, -0.15, 0.2), Vec3(-0.2, 0.1, -0.3)}) {
    Vec9 q;
    REQUIRE(model.inverse_kinematics(x, q) == core::IkStatus::kOk);
    for (int i = 0; i < 3; ++i) {
      const std::string n = std::to_string(i + 1);
      d->qpos[m->jnt_qposadr[mj_name2id(m, mjOBJ_JOINT, ("q" + n + "1").c_str())]] = q[3 * i];
      d->qpos[m->jnt_qposadr[mj_name2id(m, mjOBJ_JOINT, ("q" + n + "2").c_str())]] = q[3 * i + 1];
    }
    d->qpos[m->jnt_qposadr[mj_name2id(m, mjOBJ_JOINT, "q13")]] = q[2];
    mju_zero(d->qvel, m->nv);
    mj_forward(m, d);
    const int pb = mj_name2id(m, mjOBJ_BODY, "platform");
    CHECK(d->xpos[3 * pb] == Approx(x[0]).margin(1e-12));
    CHECK(d->xpos[3 * pb + 1] == Approx(x[1]).margin(1e-12));
    CHECK(std::atan2(d->xmat[9 * pb + 3], d->xmat[9 * pb]) == Approx(x[2]).margin(1e-12));
    Vec3 xs, xds;
    sim.platform_state(xs, xds);
    CHECK((xs - x).norm() < 1e-12);
    core::Workspace ws;
    REQUIRE(model.kinematics(x, Vec3::Zero(), ws));
    for (int i = 0; i < 3; ++i) {
      const int b2 = mj_name2id(m, mjOBJ_BODY, ("chain" + std::to_string(i + 1) + "_link2").c_str());
      CHECK(d->xpos[3 * b2] == Approx(ws.B[i][0]).margin(1e-12));
      CHECK(d->xpos[3 * b2 + 1] == Approx(ws.B[i][1]).margin(1e-12));
    }
  }
  // Mass properties from the robot file.
  const int b1 = mj_name2id(m, mjOBJ_BODY, "chain2_link1");
  CHECK(m->body_mass[b1] == Approx(robot.mass.m1_kg));
  CHECK(m->body_inertia[3 * b1 + 2] == Approx(robot.mass.I1_kgm2));
  CHECK(m->body_ipos[3 * b1] == Approx(robot.com.s1_m));
  // Viscous friction is applied by the bridge explicitly (MuJoCo's dof_damping would be
  // integrated implicitly while qacc and the IMU report the explicit value).
  const int j = mj_name2id(m, mjOBJ_JOINT, "q22");
  for (int v = 0; v < m->nv; ++v) CHECK(m->dof_damping[v] == 0.0);
  // Coulomb friction: applied by the bridge (tanh law, default) or MuJoCo's frictionloss.
  CHECK(m->dof_frictionloss[m->jnt_dofadr[j]] == 0.0);
  ScenarioConfig sf = scenario("contact_free_rectangle", {"sim.coulomb_model=frictionloss"});
  Sim simf(robot, sf.sim, sf.obstacle, Vec3::Zero());
  CHECK(simf.mj_model()->dof_frictionloss[m->jnt_dofadr[j]] ==
        Approx(robot.dynamics.friction[1].coulomb_passive_Nm));
}

TEST_CASE("Rectangle reaches the paper's speed and acceleration", "[bridge][trajectory]") {
  const ScenarioConfig sc = scenario("contact_free_rectangle");
  const core::Model model(simulated_model_config(sim_robot()));
  auto traj = make_trajectory(sc, model);
  double v, a;
  core::trajectory_peaks(*traj, 1e-4, v, a);
  CHECK(v == Approx(1.41).margin(1e-3));
  CHECK(a == Approx(12.44).margin(1e-2));
}

TEST_CASE("A trajectory outside the task space is refused", "[bridge][trajectory]") {
  const core::Model model(simulated_model_config(sim_robot()));
  const ScenarioConfig sc = scenario("contact_free_rectangle", {"trajectory.size_m=[0.6, 0.6]"});
  try {
    make_trajectory(sc, model);
    FAIL("not refused");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()).find("leaves the task space") != std::string::npos);
  }
}

TEST_CASE("Model consistency and loop closure on the fast rectangle", "[bridge][consistency]") {
  const std::string cm = GENERATE(as<std::string>{}, "tanh", "frictionloss");
  Loop L(scenario("contact_free_rectangle", {"sim.coulomb_model=" + cm}));
  double err_sliding = 0;
  const core::Model& model = L.model;
  core::Workspace ws;
  double peak = 0, err_max = 0, loop_max = 0, track_max = 0;
  L.run(static_cast<long>(L.traj->duration() * 1000), [&](long k, const core::TrajectorySample& ref,
                                                          const SampleTruth& tr) {
    REQUIRE(model.kinematics(tr.x, tr.xd, ws));
    model.dynamics(ws);
    // Eq. (1) with F_ext = 0 solved for the motor torques at the simulated acceleration.
    const Vec3 F = ws.M_x * tr.xdd + ws.c_x + ws.g_x + ws.F_fr_x;
    const Vec3 tau_id = model.motor_torque(ws, F);
    peak = std::max(peak, tr.tau_m.cwiseAbs().maxCoeff());
    const double e_k = (tau_id - tr.tau_m).cwiseAbs().maxCoeff();
    err_max = std::max(err_max, e_k);
    // Sliding: every friction joint faster than 0.01 rad/s (outside MuJoCo's stiction zone).
    bool sliding = true;
    for (int i = 0; i < 3; ++i)
      sliding = sliding && std::abs(ws.qd[3 * i]) > 0.01 && std::abs(ws.qd[3 * i + 1]) > 0.01;
    if (sliding) err_sliding = std::max(err_sliding, e_k);
    loop_max = std::max(loop_max, tr.loop_closure_err_m);
    track_max = std::max(track_max, (ref.x - tr.x).head<2>().norm());
  });
  std::printf("[consistency %s] peak |tau| %.3f Nm, max |tau_id - tau_sim| %.4f Nm = %.3f %% of peak "
              "(%.3f %% while all friction joints slide); loop closure max %.4f mm; tracking max "
              "%.3f mm\n", cm.c_str(), peak, err_max, 100 * err_max / peak, 100 * err_sliding / peak,
              loop_max * 1e3, track_max * 1e3);
  // The robot files' smoothed Coulomb law (tanh(qd / 0.01 rad/s)) keeps every sample, joint
  // reversals included, within 1 % of peak (issue 3's figure; with 1e-3 rad/s the switching
  // within ~1 ms reached 1.9 %). MuJoCo's stick-slip frictionloss differs by up to the Coulomb
  // torque (~0.6 Nm) at breakaway, so it gets a looser bound.
  CHECK(err_sliding < 0.01 * peak);
  if (cm == "tanh") CHECK(err_max < 0.01 * peak);
  // All joint friction applied explicitly and each chain's own th1, th3 (Model::chain_kappa):
  // 0.070 % measured (0.113 % with th1, th3 shared by chains of unequal link 1; 0.64 % while
  // MuJoCo integrated the viscous and the tanh's linear part as implicit damping).
  if (cm == "tanh") CHECK(err_max < 0.001 * peak);
  if (cm == "frictionloss") CHECK(err_max < 0.05 * peak);
  CHECK(loop_max < 1e-4);
}

TEST_CASE("MuJoCo's IMU agrees with the measurement model (eqs. 8-9)", "[bridge][imu]") {
  // substeps 1: the IMU window is the sample start alone, so MuJoCo's sensors must equal the
  // model at (x, xd, xdd) to rounding (site pose and frame). substeps 4 (the scenarios'): the
  // IMU sample is the sensor averaged over [t_k - T/2, t_k + T/2] and the model is evaluated at
  // t_k with the window's mean acceleration; they differ by the window's second-order terms
  // (measured 1.2e-5 m/s^2, 8.5e-5 rad/s; the BMI160's noise in 1 Hz is 1.8e-3 m/s^2 and
  // 1.2e-4 rad/s).
  const int substeps = GENERATE(1, 4);
  std::vector<std::string> sets{"sim.substeps=" + std::to_string(substeps)};
  if (substeps == 1) sets.insert(sets.end(), {"sim.eq_timeconst_s=0.002", "sim.friction_timeconst_s=0.002"});
  Loop L(scenario("contact_free_rectangle", sets));
  const SimImuConfig& imu = L.sc.sim.imu;
  const Vec3 eul = imu.euler_xyz_deg * core::kDegToRad;
  double ea = 0, ew = 0, amax = 0;
  L.run(2500, [&](long, const core::TrajectorySample&, const SampleTruth& tr) {
    Vec3 w, f;
    core::imu_output<double>(tr.x, tr.xd, substeps == 1 ? tr.xdd : tr.xdd_mean, imu.position_m,
                             eul, L.robot.dynamics.gravity_mps2, w, f);
    ea = std::max(ea, (f - tr.f_S).cwiseAbs().maxCoeff());
    ew = std::max(ew, (w - tr.omega_S).cwiseAbs().maxCoeff());
    amax = std::max(amax, tr.xdd.head<2>().norm());
  });
  std::printf("[imu, %d substeps] max |f_mujoco - f_model| %.3g m/s^2, max |w_mujoco - w_model| "
              "%.3g rad/s (peak acc %.2f m/s^2)\n", substeps, ea, ew, amax);
  CHECK(amax > 10.0);
  CHECK(ea < (substeps == 1 ? 1e-6 : 5e-5));
  CHECK(ew < (substeps == 1 ? 1e-9 : 2e-4));
}

TEST_CASE("Every scenario's trajectory is accepted and the obstacle-free ones touch nothing",
          "[bridge][scenario]") {
  for (const char* n : {"contact_free_rectangle", "platform_collision", "link1_collision",
                        "link2_collision", "chain_clamping", "excitation"}) {
    INFO(n);
    Loop L(scenario(n));
    const long N = std::min<long>(static_cast<long>(L.sc.duration_s * 1000), 30000);
    std::uint32_t mask = 0;
    double fmax = 0, loop_max = 0, vmax = 0, amax = 0, phimax = 0;
    long first = -1;
    L.run(N, [&](long k, const core::TrajectorySample&, const SampleTruth& tr) {
      vmax = std::max(vmax, tr.xd.head<2>().norm());
      amax = std::max(amax, tr.xdd.head<2>().norm());
      phimax = std::max(phimax, std::abs(tr.x[2]));
      mask |= tr.body_mask;
      fmax = std::max(fmax, tr.contact_force_n);
      loop_max = std::max(loop_max, tr.loop_closure_err_m);
      if (first < 0 && tr.body_mask) first = k;
    });
    std::printf("[scenario %s] bodies 0x%02x, first contact at sample %ld, max contact force %.1f N, "
                "loop closure max %.4f mm, peak %.2f m/s, %.2f m/s^2, |phi| %.1f deg\n", n, mask,
                first, fmax, loop_max * 1e3, vmax, amax, phimax / core::kDegToRad);
    if (!L.sc.obstacle.enabled) CHECK(mask == 0u);
  }
}

TEST_CASE("Contact wrench (eq. 2) closes eq. (1) while pressed against the obstacle", "[bridge][wrench]") {
  // Eq. (1): M_x xdd + c_x + g_x + F_fr,x = F_m,x + F_ext,x with F_m,x = J_qa_x^T tau_m: the true
  // contact wrench projected by the contact Jacobians must close the balance (near rest the
  // left side is ~0 and F_ext,x balances the motors alone).
  for (const char* n : {"platform_collision", "link1_collision", "link2_collision", "chain_clamping"}) {
    INFO(n);
    Loop L(scenario(n, {"duration_s=3.0"}));
    core::Workspace ws, ws2;
    SampleTruth last;
    L.run(static_cast<long>(L.sc.duration_s * 1000),
          [&](long, const core::TrajectorySample&, const SampleTruth& tr) { last = tr; });
    REQUIRE(last.n_contacts > 0);
    const Vec3 F_ext = contact_wrench_x(L.model, last, ws);
    REQUIRE(L.model.kinematics(last.x, last.xd, ws2));
    L.model.dynamics(ws2);
    const Vec3 F_m = L.model.motor_wrench(ws2, last.tau_m);
    const Vec3 lhs = ws2.M_x * last.xdd + ws2.c_x + ws2.g_x + ws2.F_fr_x;
    const Vec3 res = F_m + F_ext - lhs;
    std::printf("[wrench %s] speed %.1e m/s, F_ext,x = [%.2f N, %.2f N, %.3f Nm], F_m,x + F_ext,x = "
                "[%.3f, %.3f, %.4f], eq. (1) residual [%.4f, %.4f, %.5f]\n", n,
                last.xd.head<2>().norm(), F_ext[0], F_ext[1], F_ext[2], (F_m + F_ext)[0],
                (F_m + F_ext)[1], (F_m + F_ext)[2], res[0], res[1], res[2]);
    CHECK(F_ext.head<2>().norm() > 10.0);
    CHECK(res.head<2>().norm() < 0.01 * F_ext.head<2>().norm());
    CHECK(std::abs(res[2]) < 0.01 * F_ext.head<2>().norm() * 0.1);
  }
}

TEST_CASE("Scenario config: shipped files load, a value beyond any key's bound is refused by name",
          "[bridge][scenario][config]") {
  for (const char* n : {"contact_free_rectangle", "platform_collision", "link1_collision",
                        "link2_collision", "chain_clamping", "excitation", "excitation_ident"}) {
    INFO(n);
    CHECK_NOTHROW(scenario(n));
  }
  // (scenario, override beyond the documented range in scenario.h / core headers, key named)
  const char* cases[][3] = {
      {"platform_collision", "duration_s=1e300", "duration_s"},
      {"platform_collision", "watchdog_ms=1e300", "watchdog_ms"},
      {"platform_collision", "approach_speed_mps=5", "approach_speed_mps"},
      {"platform_collision", "seed=-1", "seed"},
      {"platform_collision", "trajectory.max_speed_mps=1e300", "trajectory.max_speed_mps"},
      {"platform_collision", "trajectory.max_accel_mps2=1e4", "trajectory.max_accel_mps2"},
      {"platform_collision", "trajectory.max_rate_dps=1e4", "trajectory.max_rate_dps"},
      {"platform_collision", "trajectory.max_angacc_dps2=1e7", "trajectory.max_angacc_dps2"},
      {"platform_collision", "trajectory.start_dwell_s=1e300", "trajectory.start_dwell_s"},
      {"platform_collision", "trajectory.waypoints=[0, 0, 0, 5, 0, 0]", "trajectory.waypoints[3]"},
      {"platform_collision", "trajectory.waypoints=[0, 0, 0, 0, 0, 400]", "trajectory.waypoints[5]"},
      {"contact_free_rectangle", "trajectory.center_m=[3, 0]", "trajectory.center_m[0]"},
      {"contact_free_rectangle", "trajectory.size_m=[0.4, 5]", "trajectory.size_m[1]"},
      {"contact_free_rectangle", "trajectory.corner_phi_deg=[0, 0, 0, 1e300]",
       "trajectory.corner_phi_deg[3]"},
      {"excitation", "trajectory.fourier.duration_s=1e300", "trajectory.fourier.duration_s"},
      {"excitation", "trajectory.fourier.ramp_s=1e3", "trajectory.fourier.ramp_s"},
      {"excitation", "trajectory.fourier.center_m=[0, 2]", "trajectory.fourier.center_m[1]"},
      {"excitation", "trajectory.fourier.center_phi_deg=1e3", "trajectory.fourier.center_phi_deg"},
      {"excitation", "trajectory.fourier.amplitude_m_m_deg=[0.1, 0.1, 1e3]",
       "trajectory.fourier.amplitude_m_m_deg[2]"},
      {"excitation", "trajectory.fourier.seed=-3", "trajectory.fourier.seed"},
      {"platform_collision", "sim.eq_timeconst_s=1", "sim.eq_timeconst_s"},
      {"platform_collision", "sim.eq_dampratio=1e300", "sim.eq_dampratio"},
      {"platform_collision", "sim.eq_solimp=[0.9, 0.9, 5]", "sim.eq_solimp[2]"},
      {"platform_collision", "sim.friction_timeconst_s=1", "sim.friction_timeconst_s"},
      {"platform_collision", "sim.encoder.noise_deg=1e300", "sim.encoder.noise_deg"},
      {"platform_collision", "sim.encoder.resolution_deg=20", "sim.encoder.resolution_deg"},
      {"platform_collision", "sim.torque_noise_Nm=1e300", "sim.torque_noise_Nm"},
      {"platform_collision", "sim.imu.accel_noise_ug_per_rthz=1e300", "sim.imu.accel_noise_ug_per_rthz"},
      {"platform_collision", "sim.imu.gyro_noise_dps_per_rthz=100", "sim.imu.gyro_noise_dps_per_rthz"},
      {"platform_collision", "sim.imu.accel_resolution_mps2=5", "sim.imu.accel_resolution_mps2"},
      {"platform_collision", "sim.imu.gyro_resolution_dps=5", "sim.imu.gyro_resolution_dps"},
      {"platform_collision", "obstacle.position_m=[1e300, 0]", "obstacle.position_m[0]"},
      {"platform_collision", "obstacle.friction_velocity_mps=1e300", "obstacle.friction_velocity_mps"},
      {"platform_collision", "reaction.max_distance_m_m_deg=[0.1, 0.1, 1e300]",
       "reaction.max_distance_m_m_deg[2]"},
      {"platform_collision", "reaction.move.max_speed_mps=1e300", "reaction.move.max_speed_mps"},
      {"platform_collision", "controller.max_torque_Nm=1e300", "controller.max_torque_Nm"},
  };
  for (const auto& c : cases) {
    INFO(c[1]);
    const std::string file = repo(std::string("config/scenarios/") + c[0] + ".yaml");
    CHECK_THROWS_WITH(load_scenario(file, {c[1]}),
                      Catch::StartsWith(file) && Catch::Contains(std::string("key '") + c[2] + "'"));
  }
  const std::string exc = repo("config/scenarios/excitation.yaml");
  CHECK_THROWS_WITH(load_scenario(exc, {"trajectory.fourier.harmonics=1",
                                        "trajectory.fourier.sin_m_m_deg=[5, 0, 0]",
                                        "trajectory.fourier.cos_m_m_deg=[0, 0, 0]"}),
                    Catch::Contains("key 'trajectory.fourier.sin_m_m_deg[0]'"));
  // a directory, or no file at all: a config error naming the path (yaml-cpp alone aborts)
  CHECK_THROWS_WITH(load_scenario(repo("config/scenarios"), {}),
                    Catch::Contains(repo("config/scenarios") + ": cannot open file: is a directory"));
  CHECK_THROWS_WITH(load_scenario(repo("config/scenarios/nope.yaml"), {}),
                    Catch::Contains("nope.yaml: cannot open file: no such file"));
}
