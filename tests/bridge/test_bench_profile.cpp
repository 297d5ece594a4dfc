// The bench profile of the simulated robot (sim.profile: bench, issue 13): what it sets, and that
// each of its effects acts as configured: the Hunt-Crossley contact law, the drive's current loop,
// its torque ripple and the current quantisation of the measured torque.
#include <catch2/catch.hpp>
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "bridge.h"
#include "closed_loop.h"
#include "reflex/config/robot_yaml.h"

#include <mujoco/mujoco.h>
#include <vector>

using namespace reflex;
using namespace reflex::bridge;
using core::Vec3;

namespace {

std::string repo(const std::string& p) { return std::string(REFLEX_SOURCE_DIR) + "/" + p; }

ScenarioConfig scenario(const std::string& name, const std::vector<std::string>& sets = {}) {
  return load_scenario(repo("config/scenarios/" + name + ".yaml"), sets);
}


// Ringing frequency [Hz] of a joint's rate after a 1 ms torque pulse on motor 1 (zero crossings).
double ringing_hz(const core::RobotConfig& robot, const ScenarioConfig& sc, const char* joint, int n_samples) {
  const core::Model model(simulated_model_config(robot));
  Sim sim(robot, sc.sim, sc.obstacle, make_trajectory(sc, model)->start());
  const int adr = sim.mj_model()->jnt_qposadr[mj_name2id(sim.mj_model(), mjOBJ_JOINT, joint)];
  SampleTruth tr;
  std::vector<double> v;
  for (int k = 0; k < n_samples; ++k) {
    sim.step(k == 0 ? Vec3(5.0, 0.0, 0.0) : Vec3::Zero(), tr);
    v.push_back(sim.mj_data()->qvel[adr]);
  }
  double mean = 0.0;
  for (std::size_t i = 5; i < v.size(); ++i) mean += v[i];
  mean /= static_cast<double>(v.size() - 5);
  std::vector<double> cross;
  for (std::size_t i = 6; i < v.size(); ++i) {
    const double a = v[i - 1] - mean, b = v[i] - mean;
    if ((a < 0.0) != (b < 0.0)) cross.push_back(static_cast<double>(i - 1) + a / (a - b));
  }
  if (cross.size() < 10) return 0.0;
  return 0.5 * (cross.size() - 1) / ((cross.back() - cross.front()) * 1e-3);
}
}  // namespace

TEST_CASE("Bench profile: sets the bench's effects, each key still overrides, unknown profiles refused",
          "[bridge][profile]") {
  const ScenarioConfig ideal = scenario("platform_collision");
  CHECK(ideal.sim.profile == "ideal");
  CHECK(ideal.sim.imu.delay_ms == 0);
  CHECK(ideal.obstacle.contact_law == "kelvin_voigt");
  CHECK(ideal.sim.drive.current_bandwidth_hz == 0.0);
  CHECK(ideal.sim.drive.ripple_Nm == 0.0);
  CHECK(ideal.sim.torque.resolution_Nm == 0.0);

  const ScenarioConfig bench = scenario("platform_collision", {"sim.profile=bench"});
  CHECK(bench.sim.imu.delay_ms == 3);
  CHECK(bench.obstacle.contact_law == "hunt_crossley");
  CHECK(bench.sim.drive.current_bandwidth_hz == 1000.0);
  CHECK(bench.sim.drive.ripple_Nm == 0.2);
  CHECK(bench.sim.torque.resolution_Nm == 0.02);
  CHECK(bench.sim.clearance.elbow_play_mm == 0.0);  // an option (docs/bench-profile.md, "Clearance")
  CHECK(bench.sim.integrator == "euler");
  // A body region sets the obstacle's stiffness from the repository's table (ISO/TS 15066 A.3).
  CHECK(scenario("platform_collision", {"obstacle.body_region=forearm"}).obstacle.stiffness_N_per_m == 40000.0);
  CHECK(scenario("platform_collision", {"obstacle.body_region=abdomen"}).obstacle.stiffness_N_per_m == 10000.0);
  CHECK_THROWS_WITH(scenario("platform_collision", {"obstacle.body_region=elbowx"}),
                    Catch::Contains("obstacle.body_region") && Catch::Contains("forearm") && Catch::Contains("elbowx"));
  CHECK_THROWS_WITH(scenario("platform_collision", {"sim.integrator=rk5"}), Catch::Contains("sim.integrator"));

  const ScenarioConfig mixed = scenario("platform_collision", {"sim.profile=bench", "sim.imu.delay_ms=4",
                                                               "obstacle.contact_law=kelvin_voigt"});
  CHECK(mixed.sim.imu.delay_ms == 4);
  CHECK(mixed.obstacle.contact_law == "kelvin_voigt");
  CHECK(mixed.sim.drive.ripple_Nm == 0.2);

  try {
    scenario("platform_collision", {"sim.profile=real"});
    FAIL("accepted sim.profile=real");
  } catch (const std::exception& e) {
    CHECK_THAT(e.what(), Catch::Contains("sim.profile") && Catch::Contains("real"));
  }
  CHECK_THROWS(scenario("platform_collision", {"sim.drive.current_bandwidth_hz=5"}));  // [10, 1e5] or 0
}

TEST_CASE("Hunt-Crossley contact: no force step at first touch, secant stiffness at 1 mm, pen^n growth",
          "[bridge][profile][contact]") {
  ObstacleConfig kv;
  kv.stiffness_N_per_m = 75000.0;
  kv.damping_Ns_per_m = 100.0;
  ObstacleConfig hc = kv;
  hc.contact_law = "hunt_crossley";
  hc.hc_exponent = 1.5;
  hc.hc_alpha_s_per_m = 1.0;
  // First touch at 0.45 m/s (the platform collision): Kelvin-Voigt jumps by c v = 45 N.
  CHECK(contact_normal_force(kv, 1e-9, 0.45) == Approx(45.0).epsilon(1e-3));
  CHECK(contact_normal_force(hc, 1e-9, 0.45) < 1e-6);
  // Static: the secant stiffness at the reference penetration, then pen^1.5.
  CHECK(contact_normal_force(hc, 1e-3, 0.0) == Approx(75.0));
  CHECK(contact_normal_force(hc, 4e-3, 0.0) == Approx(75.0 * 8.0));
  // The damping term scales with the elastic force: (1 + 3/2 alpha rate).
  CHECK(contact_normal_force(hc, 2e-3, 0.4) == Approx(contact_normal_force(hc, 2e-3, 0.0) * 1.6));
  // Separating fast: never a pulling force.
  CHECK(contact_normal_force(hc, 1e-3, -10.0) == 0.0);
  CHECK(contact_normal_force(kv, 1e-4, -10.0) == 0.0);
  CHECK(contact_normal_force(hc, 0.0, 1.0) == 0.0);
}

TEST_CASE("Drive current loop: the measured torque follows a command step as 1 - exp(-2 pi f t)",
          "[bridge][profile][drive]") {
  const core::RobotConfig robot = config::load_robot(repo("config/robots/imes_bench_sim.yaml"));
  ScenarioConfig sc = scenario("contact_free_rectangle", {"sim.drive.current_bandwidth_hz=200"});
  const core::Model model(simulated_model_config(robot));
  Sim sim(robot, sc.sim, sc.obstacle, make_trajectory(sc, model)->start());
  const Vec3 step(1.0, -2.0, 0.5);
  const double h = 1e-3 / sc.sim.substeps, w = 2.0 * M_PI * 200.0;
  SampleTruth tr;
  for (int k = 0; k < 6; ++k) {
    sim.step(step, tr);
    // tau_m: the current in the sample's first substep, 4k + 1 substeps after the step.
    const double g = 1.0 - std::exp(-w * h * (sc.sim.substeps * k + 1));
    INFO("sample " << k);
    CHECK((tr.tau_m - g * step).norm() < 1e-12);
  }
}

TEST_CASE("Drive torque ripple: the motion obeys eq. (1) with the ripple torque, not without",
          "[bridge][profile][drive]") {
  // The ripple R sin(c q_i1) acts on the links but is not in the measured current: eq. (1) closes
  // with tau_m + ripple and leaves the ripple's motor wrench as residual with tau_m alone.
  const double R = 2.0, c = 36.0;
  ScenarioConfig sc = scenario("contact_free_rectangle",
                               {"sim.drive.ripple_Nm=2", "sim.drive.ripple_cycles_per_rev=36", "duration_s=0.8"});
  const core::RobotConfig robot = config::load_robot(repo("config/robots/imes_bench_sim.yaml"));
  const core::Model model(simulated_model_config(robot));
  core::Workspace wsd;
  double ss_with = 0.0, ss_without = 0.0, ss_ripple = 0.0;
  int n = 0;
  test::ClosedLoop(robot, sc).run(800, [&](long k, const core::TrajectorySample&, const SampleTruth& tr) {
    if (k < 300) return;
    REQUIRE(model.kinematics(tr.x, tr.xd, wsd));
    model.dynamics(wsd);
    Vec3 ripple;
    for (int i = 0; i < 3; ++i) ripple[i] = R * std::sin(c * tr.q_a[i]);
    const Vec3 lhs = wsd.M_x * tr.xdd + wsd.c_x + wsd.g_x + wsd.F_fr_x;
    ss_with += (model.motor_wrench(wsd, tr.tau_m + ripple) - lhs).head<2>().squaredNorm();
    ss_without += (model.motor_wrench(wsd, tr.tau_m) - lhs).head<2>().squaredNorm();
    ss_ripple += model.motor_wrench(wsd, ripple).head<2>().squaredNorm();
    ++n;
  });
  const double rms_with = std::sqrt(ss_with / n), rms_without = std::sqrt(ss_without / n),
               rms_ripple = std::sqrt(ss_ripple / n);
  std::printf("[ripple] eq. (1) residual rms: %.3f N with the ripple, %.3f N without; ripple's "
              "motor wrench rms %.3f N\n", rms_with, rms_without, rms_ripple);
  CHECK(rms_ripple > 1.0);
  CHECK(rms_without == Approx(rms_ripple).epsilon(0.1));
  CHECK(rms_with < 0.1 * rms_without);
}

TEST_CASE("Drive-train compliance: the rotor rings at the frequency the set stiffness gives",
          "[bridge][profile][drive]") {
  // After a 1 ms torque pulse on motor 1 the coupling's deflection rings at
  // omega^2 = k (1/J_m + 1/I_link), I_link >= I1 - J_m (the link alone, or more with the chain).
  const double k = 2000.0, J = 0.01;
  ScenarioConfig sc = scenario("contact_free_rectangle",
                               {"sim.drive.stiffness_Nm_per_rad=2000", "sim.drive.damping_Nms_per_rad=0",
                                "sim.drive.rotor_inertia_kgm2=0.01", "sim.torque_noise_Nm=0"});
  core::RobotConfig robot = config::load_robot(repo("config/robots/imes_bench_sim.yaml"));
  // Without joint friction: near zero speed the tanh Coulomb law damps like c / eps and would
  // swallow the ringing of a light rotor.
  for (auto& fr : robot.dynamics.friction) fr = core::ChainFriction{};
  const core::Model model(simulated_model_config(robot));
  {
    Sim sim(robot, sc.sim, sc.obstacle, make_trajectory(sc, model)->start());
    REQUIRE(sim.xml().find("chain1_rotor") != std::string::npos);
  }
  const double f = ringing_hz(robot, sc, "q11", 300);  // the coupling's deflection rate
  REQUIRE(f > 0.0);
  const double f_lo = std::sqrt(k / J) / (2.0 * M_PI);
  const double f_hi = std::sqrt(k * (1.0 / J + 1.0 / (robot.mass.I1_kgm2 - J))) / (2.0 * M_PI);
  std::printf("[compliance] ringing at %.1f Hz (bounds %.1f .. %.1f Hz)\n", f, f_lo, f_hi);
  CHECK(f > 0.97 * f_lo);
  CHECK(f < 1.03 * f_hi);
  // Rigid is the default: no rotor body.
  Sim rigid(robot, scenario("contact_free_rectangle").sim, sc.obstacle, make_trajectory(sc, model)->start());
  CHECK(rigid.xml().find("rotor") == std::string::npos);
  // A stiffness the explicit step cannot carry is refused with the key's name.
  ScenarioConfig stiff = scenario("contact_free_rectangle", {"sim.drive.stiffness_Nm_per_rad=1e7"});
  CHECK_THROWS_WITH(Sim(robot, stiff.sim, stiff.obstacle, make_trajectory(stiff, model)->start()),
                    Catch::Contains("sim.drive.stiffness_Nm_per_rad"));
}

TEST_CASE("interval_mean: exact on a piecewise-linear signal, clipped to the samples", "[bridge][profile][imu]") {
  const double t[] = {0.0, 1.0, 2.0, 4.0};
  const Vec3 y[] = {Vec3(0, 0, 1), Vec3(1, 2, 1), Vec3(2, 4, 1), Vec3(4, 8, 1)};  // y = (t, 2t, 1)
  Vec3 m;
  REQUIRE(interval_mean(t, y, 4, 0.5, 3.5, m));
  CHECK((m - Vec3(2.0, 4.0, 1.0)).norm() < 1e-12);  // a ramp's mean is its value mid-interval
  REQUIRE(interval_mean(t, y, 4, -3.0, 1.0, m));     // clipped to [0, 1]
  CHECK((m - Vec3(0.5, 1.0, 1.0)).norm() < 1e-12);
  CHECK_FALSE(interval_mean(t, y, 4, 5.0, 6.0, m));
}

TEST_CASE("IMU board at 1.6 kHz integrated into 1 kHz: the samples lag by the windows' mean age",
          "[bridge][profile][imu]") {
  // Each board sample m averages (tau_m - L, tau_m], L = 625 us; sample k averages the board
  // samples with tau_m in (t_k - 1 ms, t_k]. Against the ideal 1 kHz IMU (a window centred on
  // t_k) the signal lags by the mean over k of t_k - mean_m(tau_m - L/2).
  const core::RobotConfig robot = config::load_robot(repo("config/robots/imes_bench_sim.yaml"));
  auto run = [&](const std::vector<std::string>& sets) {
    std::vector<Vec3> f;
    test::ClosedLoop(robot, scenario("contact_free_rectangle", sets))
        .run(2000, [&](long, const core::TrajectorySample&, const SampleTruth& tr) { f.push_back(tr.f_S); });
    return f;
  };
  const std::vector<Vec3> ideal = run({}), board = run({"sim.imu.rate_hz=1600"});
  double expect = 0.0;
  for (int k = 0; k < 1600; ++k) {  // 1.6 kHz and 1 kHz share a period of 5 ms: any span of them
    const double tk = k * 1e-3, L = 1.0 / 1600.0;
    double sum = 0.0;
    int n = 0;
    for (int m = 0; m * L <= tk + 1e-12; ++m)
      if (m * L > tk - 1e-3 + 1e-12) {
        sum += m * L - L / 2;
        ++n;
      }
    expect += tk - sum / n;
  }
  expect /= 1600.0;
  // The lag d that best maps the ideal signal onto the board's (linear interpolation, 10 us grid).
  double best_d = 0.0, best = 1e300;
  for (double d = 0.0; d <= 2e-3; d += 1e-5) {
    double ss = 0.0;
    for (int k = 100; k < 1990; ++k) {
      const double tt = k - d * 1e3;  // [samples]
      const int i = static_cast<int>(std::floor(tt));
      const double u = tt - i;
      const Vec3 yi = (1.0 - u) * ideal[i] + u * ideal[i + 1];
      ss += (board[k] - yi).head<2>().squaredNorm();
    }
    if (ss < best) {
      best = ss;
      best_d = d;
    }
  }
  std::printf("[imu 1.6 kHz] lag %.3f ms (windows' mean age %.3f ms)\n", best_d * 1e3, expect * 1e3);
  CHECK(expect == Approx(0.75e-3).epsilon(1e-3));  // L/2 + the board samples' mean age in 1 ms
  CHECK(std::abs(best_d - expect) < 0.1e-3);
}


TEST_CASE("Link 2 flexibility: the bending mode rings, and its frequency goes with sqrt(stiffness)",
          "[bridge][profile][structure]") {
  core::RobotConfig robot = config::load_robot(repo("config/robots/imes_bench_sim.yaml"));
  for (auto& fr : robot.dynamics.friction) fr = core::ChainFriction{};  // see the compliance test
  const ScenarioConfig soft = scenario("contact_free_rectangle", {"sim.structure.link2_stiffness_Nm_per_rad=500"});
  const ScenarioConfig stiff = scenario("contact_free_rectangle", {"sim.structure.link2_stiffness_Nm_per_rad=2000"});
  const double f1 = ringing_hz(robot, soft, "f1", 400), f4 = ringing_hz(robot, stiff, "f1", 400);
  std::printf("[link 2 bending] %.1f Hz at 500 Nm/rad, %.1f Hz at 2000 Nm/rad (ratio %.3f, sqrt(4) = 2)\n", f1, f4,
              f4 / f1);
  REQUIRE(f1 > 0.0);
  CHECK(f4 / f1 == Approx(2.0).epsilon(0.1));
  // The split link is the rigid one at zero deflection: the same platform pose at the start.
  const core::Model model(simulated_model_config(robot));
  Sim a(robot, soft.sim, soft.obstacle, make_trajectory(soft, model)->start());
  Sim b(robot, scenario("contact_free_rectangle").sim, soft.obstacle, make_trajectory(soft, model)->start());
  Vec3 xa, xda, xb, xdb;
  a.platform_state(xa, xda);
  b.platform_state(xb, xdb);
  CHECK((xa - xb).norm() < 1e-12);
  CHECK(a.xml().find("chain2_link2b") != std::string::npos);
  CHECK(b.xml().find("link2b") == std::string::npos);
  ScenarioConfig too = scenario("contact_free_rectangle", {"sim.structure.link2_stiffness_Nm_per_rad=1e7"});
  CHECK_THROWS_WITH(Sim(robot, too.sim, too.obstacle, make_trajectory(too, model)->start()),
                    Catch::Contains("sim.structure.link2_stiffness_Nm_per_rad"));
}

TEST_CASE("Elbow clearance: the law, no force within the play, the set stiffness beyond it",
          "[bridge][profile][clearance]") {
  ClearanceConfig c;
  c.elbow_play_mm = 0.05;
  c.stiffness_N_per_m = 1e6;
  c.damping_Ns_per_m = 100.0;
  CHECK(clearance_force(c, Vec2(0.03e-3, -0.03e-3), Vec2(1.0, 1.0)).norm() == 0.0);  // |r| = 42 um < 50 um
  // 20 um beyond the play along x, at rest: 20 N back towards the centre.
  CHECK((clearance_force(c, Vec2(0.07e-3, 0.0), Vec2::Zero()) - Vec2(-20.0, 0.0)).norm() < 1e-9);
  // Moving outwards adds d v; moving inwards fast never pulls.
  CHECK((clearance_force(c, Vec2(0.0, 0.07e-3), Vec2(0.3, 0.1)) - Vec2(0.0, -30.0)).norm() < 1e-9);
  CHECK(clearance_force(c, Vec2(0.0, 0.07e-3), Vec2(0.0, -1.0)).norm() == 0.0);
}

TEST_CASE("Elbow clearance: when the load reverses the hinge crosses the set dead band with no force",
          "[bridge][profile][clearance]") {
  // The rectangle's corners reverse the elbows' loads: each hinge travels across the bearing's
  // play (2 x play between opposite sides) with zero force inside it, and beyond it the force is
  // k (|r| - play) exactly (damping 0 here, so the law is a function of the offset alone).
  const double play = 0.05e-3, k = 5e5;
  const core::RobotConfig robot = config::load_robot(repo("config/robots/imes_bench_sim.yaml"));
  const ScenarioConfig sc = scenario("contact_free_rectangle", {"sim.clearance.elbow_play_mm=0.05",
                                                                "sim.clearance.stiffness_N_per_m=5e5",
                                                                "sim.clearance.damping_Ns_per_m=0"});
  test::ClosedLoop cl(robot, sc);
  REQUIRE(cl.sim.xml().find("r3y") != std::string::npos);
  std::array<std::vector<Vec2>, 3> r;
  long inside = 0, beyond = 0;
  double worst_law = 0.0, f_max = 0.0, dev_max = 0.0;
  cl.run(3000, [&](long kk, const core::TrajectorySample&, const SampleTruth& tr) {
    for (int i = 0; i < 3; ++i) {
      const Vec2 ri = cl.sim.elbow_offset_m(i), fi = cl.sim.elbow_force_N(i);
      r[i].push_back(ri);
      if (ri.norm() < play) {
        CHECK(fi.norm() == 0.0);
        ++inside;
      } else {
        ++beyond;
        worst_law = std::max(worst_law, std::abs(fi.norm() - k * (ri.norm() - play)));
        CHECK(fi.dot(ri) <= 0.0);  // towards the centre
        f_max = std::max(f_max, fi.norm());
      }
    }
    if (kk > 500) dev_max = std::max(dev_max, tr.loop_closure_err_m);
  });
  double span_min = 1e9, r_max = 0.0;
  for (int i = 0; i < 3; ++i) {
    double span = 0.0;  // the largest distance between two offsets of the same elbow
    for (std::size_t a = 0; a < r[i].size(); a += 5)
      for (std::size_t b = a + 5; b < r[i].size(); b += 5) span = std::max(span, (r[i][a] - r[i][b]).norm());
    for (const Vec2& v : r[i]) r_max = std::max(r_max, v.norm());
    span_min = std::min(span_min, span);
  }
  std::printf("[clearance] play %.0f um: smallest travel of an elbow %.1f um (2 x play %.0f), largest offset %.1f um, "
              "largest bearing force %.1f N, samples inside %ld / beyond %ld, law error %.2g N, loop error %.1f um\n",
              play * 1e6, span_min * 1e6, 2e6 * play, r_max * 1e6, f_max, inside, beyond, worst_law, dev_max * 1e6);
  CHECK(inside > 0);
  CHECK(beyond > 0);
  CHECK(worst_law < 1e-6);
  CHECK(span_min > 1.9 * play);                          // across the dead band
  CHECK(r_max < play + f_max / k + 1e-6);                // and no further than the contact lets it
  // No play: no slides in the model; a bearing the explicit step cannot carry is refused by name.
  const core::Model model(simulated_model_config(robot));
  const ScenarioConfig none = scenario("contact_free_rectangle");
  CHECK(Sim(robot, none.sim, none.obstacle, make_trajectory(none, model)->start()).xml().find("slide") == std::string::npos);
  const ScenarioConfig stiff = scenario("contact_free_rectangle", {"sim.clearance.elbow_play_mm=0.05",
                                                                   "sim.clearance.stiffness_N_per_m=1e9"});
  CHECK_THROWS_WITH(Sim(robot, stiff.sim, stiff.obstacle, make_trajectory(stiff, model)->start()),
                    Catch::Contains("sim.clearance.stiffness_N_per_m"));
}

TEST_CASE("RK4 integrator: fourth-order convergence where Euler is first-order, same model",
          "[bridge][profile][rk4]") {
  // A fixed torque sequence for 0.3 s from rest; the platform pose at the end against a fine
  // reference (RK4, 20 substeps). Euler's error halves with twice the substeps (first order);
  // RK4's falls far faster, and at the house's 4 substeps it is well below Euler's.
  const core::RobotConfig robot = config::load_robot(repo("config/robots/imes_bench_sim.yaml"));
  const core::Model model(simulated_model_config(robot));
  auto final_pose = [&](const char* integrator, int substeps) {
    const ScenarioConfig sc = scenario("contact_free_rectangle", {std::string("sim.integrator=") + integrator,
                                                                  "sim.substeps=" + std::to_string(substeps)});
    Sim sim(robot, sc.sim, sc.obstacle, make_trajectory(sc, model)->start());
    SampleTruth tr;
    for (int k = 0; k < 300; ++k) {
      const double t = k * 1e-3;
      sim.step(Vec3(2.0 * std::sin(2 * M_PI * 3 * t), 1.5 * std::cos(2 * M_PI * 2 * t) - 1.5, -std::sin(2 * M_PI * 5 * t)),
               tr);
    }
    Vec3 x, xd;
    sim.platform_state(x, xd);
    return x;
  };
  const Vec3 ref = final_pose("rk4", 20);
  const double e4 = (final_pose("euler", 4) - ref).head<2>().norm(), e8 = (final_pose("euler", 8) - ref).head<2>().norm();
  const double r4 = (final_pose("rk4", 4) - ref).head<2>().norm(), r8 = (final_pose("rk4", 8) - ref).head<2>().norm();
  std::printf("[rk4] platform position error after 0.3 s: Euler 4 substeps %.3g m, 8: %.3g m (ratio %.2f); "
              "RK4 4: %.3g m, 8: %.3g m (ratio %.1f)\n", e4, e8, e4 / e8, r4, r8, r4 / r8);
  CHECK(e4 / e8 == Approx(2.0).epsilon(0.3));  // first order
  CHECK(r4 / r8 > 6.0);                         // fourth order would give 16
  CHECK(r4 < 0.1 * e4);
}


TEST_CASE("Link 2 flexibility with the drive coupling: a resonance near the rotor mode, the same with RK4",
          "[bridge][profile][structure][rk4]") {
  // Bench profile on the contact-free rectangle (closed loop): the rms of chain 1's bending
  // deflection over 1.2..4 s. Near the rotor mode (~230 Hz; link 2 alone ~220 Hz at 1e4 Nm/rad)
  // the two modes resonate; at 2e4 (~310 Hz) the deflection is quasi-static. Euler and RK4 give
  // the same figures: the resonance is the model's (with its 1 kHz controller), not the step's.
  const core::RobotConfig robot = config::load_robot(repo("config/robots/imes_bench_sim.yaml"));
  auto rms = [&](const char* integrator, const char* k) {
    test::ClosedLoop cl(robot, scenario("contact_free_rectangle",
                                        {"sim.profile=bench", std::string("sim.integrator=") + integrator,
                                         std::string("sim.structure.link2_stiffness_Nm_per_rad=") + k,
                                         "sim.structure.link2_damping_Nms_per_rad=0.3"}));
    const int adr = cl.sim.mj_model()->jnt_qposadr[mj_name2id(cl.sim.mj_model(), mjOBJ_JOINT, "f1")];
    double ss = 0.0;
    int n = 0;
    cl.run(4000, [&](long kk, const core::TrajectorySample&, const SampleTruth&) {
      if (kk < 1200) return;
      const double f = cl.sim.mj_data()->qpos[adr];
      ss += f * f;
      ++n;
    });
    return std::sqrt(ss / n);
  };
  const double e10 = rms("euler", "1e4"), r10 = rms("rk4", "1e4"), e20 = rms("euler", "2e4"), r20 = rms("rk4", "2e4");
  std::printf("[link 2 + drive] bending rms: 1e4 Nm/rad Euler %.3g / RK4 %.3g mrad; 2e4 Nm/rad Euler %.3g / RK4 %.3g mrad\n",
              e10 * 1e3, r10 * 1e3, e20 * 1e3, r20 * 1e3);
  CHECK(r10 == Approx(e10).epsilon(0.1));
  CHECK(r20 == Approx(e20).epsilon(0.1));
  CHECK(e10 > 100.0 * e20);  // the resonance against the quasi-static deflection
}
