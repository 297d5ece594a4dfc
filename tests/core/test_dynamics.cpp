// Operational-space dynamics (eq. 1): symmetry and definiteness of M_x, the Mdot - 2C skew
// identity the momentum observer (eq. 3) relies on, regressor linearity, energy conservation,
// and no heap allocation in the per-sample calls.
#include <catch2/catch.hpp>

#include <atomic>
#include <cstdlib>
#include <new>
#include <random>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "test_util.h"

using namespace reflex::core;
using reflex::core::testing::rel_err;
using reflex::core::testing::task_grid;

// Counting global allocator for the no-allocation test.
static std::atomic<long> g_allocs{0};
void* operator new(std::size_t n) {
  ++g_allocs;
  if (void* p = std::malloc(n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace {
RobotConfig bench_cfg() { return RobotConfig::imes_bench(); }
}  // namespace

TEST_CASE("M_x is symmetric positive definite over the task space", "[dynamics]") {
  const Model m(bench_cfg());
  Workspace ws;
  double min_eig = 1e9, max_asym = 0;
  for (const Vec3& x : task_grid(m)) {
    REQUIRE(m.kinematics(x, Vec3::Zero(), ws));
    m.dynamics(ws);
    max_asym = std::max(max_asym, (ws.M_x - ws.M_x.transpose()).norm() / ws.M_x.norm());
    Eigen::SelfAdjointEigenSolver<Mat3> es(ws.M_x);
    min_eig = std::min(min_eig, es.eigenvalues().minCoeff());
  }
  INFO("smallest eigenvalue " << min_eig << ", asymmetry " << max_asym);
  CHECK(max_asym < 1e-12);
  CHECK(min_eig > 0.0);
}

TEST_CASE("Mdot_x - 2 C_x is skew-symmetric (Mdot by finite differences)", "[dynamics]") {
  const Model m(bench_cfg());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Workspace ws, wp, wm;
  const double h = 1e-6;
  for (const Vec3& x : task_grid(m, 7, 3)) {
    const Vec3 xd(u(rng), u(rng), 2.0 * u(rng));
    REQUIRE(m.kinematics(x, xd, ws));
    m.dynamics(ws);
    REQUIRE(m.kinematics(x + h * xd, xd, wp));
    m.dynamics(wp);
    REQUIRE(m.kinematics(x - h * xd, xd, wm));
    m.dynamics(wm);
    const Mat3 Md = (wp.M_x - wm.M_x) / (2 * h);
    const Mat3 N = Md - 2.0 * ws.C_x;
    CHECK((N + N.transpose()).norm() < 1e-6 * std::max(1.0, Md.norm()));
    // Mdot_x = C_x + C_x^T as the MO (eq. 3) uses it
    CHECK(rel_err(ws.C_x + ws.C_x.transpose(), Md) < 1e-6);
    CHECK((ws.c_x - ws.C_x * xd).norm() < 1e-12);
  }
}

TEST_CASE("regressor times parameters equals the dynamics function", "[dynamics]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.05, 2.0);
  for (int trial = 0; trial < 20; ++trial) {
    RobotConfig cfg = bench_cfg();
    VecP th;
    for (int k = 0; k < kNumParams; ++k) th[k] = pos(rng);
    cfg.dynamics.set_theta(th);
    cfg.dynamics.gravity_mps2 = Vec3(0, 0, -9.81);  // no in-plane gravity: g_x = 0
    cfg.dynamics.coulomb_smoothing_radps = 0.05;
    const Model m(cfg);
    REQUIRE(cfg.dynamics.theta() == th);
    Workspace ws;
    const Vec3 x(0.2 * u(rng), 0.2 * u(rng), 0.3 * u(rng));
    const Vec3 xd(u(rng), u(rng), 2 * u(rng)), xdd(10 * u(rng), 10 * u(rng), 30 * u(rng));
    REQUIRE(m.kinematics(x, xd, ws));
    m.dynamics(ws);
    Mat3P Y;
    m.regressor_x(ws, xdd, Y);
    const Vec3 F = ws.M_x * xdd + ws.c_x + ws.F_fr_x;
    CHECK(rel_err(Y * th, F) < 1e-12);
    Mat3P Yt;
    m.regressor_tau(ws, xdd, Yt);
    CHECK(rel_err(Yt * th, m.motor_torque(ws, F)) < 1e-10);
    // and tau maps back: J_x_qa^{-T} tau = F_m,x
    CHECK(rel_err(m.motor_wrench(ws, Yt * th), F) < 1e-10);
  }
}

TEST_CASE("in-plane gravity term is the gradient of the potential energy", "[dynamics]") {
  RobotConfig cfg = bench_cfg();
  cfg.dynamics.gravity_mps2 = Vec3(1.5, -2.0, -9.5);  // tilted bench
  const Model m(cfg);
  Workspace ws, wp, wm;
  const Vec3 x(0.05, 0.1, 0.2);
  REQUIRE(m.kinematics(x, Vec3::Zero(), ws));
  m.dynamics(ws);
  auto U = [&](const Vec3& xx) {
    Workspace w;
    m.kinematics(xx, Vec3::Zero(), w);
    const Vec2 g(cfg.dynamics.gravity_mps2.x(), cfg.dynamics.gravity_mps2.y());
    double u = -cfg.mass.mP_kg * g.dot(xx.head<2>());
    for (int i = 0; i < 3; ++i)
      u -= g.dot(cfg.dynamics.first_moment_link1_kgm * Vec2(std::cos(w.alpha[i]), std::sin(w.alpha[i])) +
                 cfg.dynamics.first_moment_link2_kgm * Vec2(std::cos(w.beta[i]), std::sin(w.beta[i])));
    return u;
  };
  for (int k = 0; k < 3; ++k) {
    Vec3 d = Vec3::Zero();
    d[k] = 1e-6;
    CHECK(ws.g_x[k] == Approx((U(x + d) - U(x - d)) / 2e-6).epsilon(1e-6).margin(1e-8));
  }
}

TEST_CASE("free motion of the model conserves kinetic energy", "[dynamics]") {
  RobotConfig cfg = bench_cfg();
  for (auto& f : cfg.dynamics.friction) f = ChainFriction{};
  const Model m(cfg);
  Workspace ws;
  // M_x xdd + c_x = 0 (eq. 1 with zero force, friction and in-plane gravity), RK4.
  auto accel = [&](const Vec3& x, const Vec3& xd) {
    REQUIRE(m.kinematics(x, xd, ws));
    m.dynamics(ws);
    return Vec3(ws.M_x.ldlt().solve(-ws.c_x));
  };
  Vec3 x(0.0, 0.0, 0.0), xd(0.4, -0.3, 1.0);
  REQUIRE(m.kinematics(x, xd, ws));
  m.dynamics(ws);
  const double T0 = Model::kinetic_energy(ws);
  const double dt = 1e-4;
  double worst = 0;
  for (int k = 0; k < 3000; ++k) {  // 0.3 s
    const Vec3 a1 = accel(x, xd);
    const Vec3 a2 = accel(x + 0.5 * dt * xd, xd + 0.5 * dt * a1);
    const Vec3 a3 = accel(x + 0.5 * dt * (xd + 0.5 * dt * a1), xd + 0.5 * dt * a2);
    const Vec3 a4 = accel(x + dt * (xd + 0.5 * dt * a2), xd + dt * a3);
    x += dt * xd + dt * dt / 6.0 * (a1 + a2 + a3);
    xd += dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4);
    REQUIRE(m.kinematics(x, xd, ws));
    m.dynamics(ws);
    worst = std::max(worst, std::abs(Model::kinetic_energy(ws) - T0) / T0);
  }
  INFO("relative kinetic-energy drift " << worst << " after 0.3 s, moved to " << x.transpose());
  CHECK((x - Vec3::Zero()).norm() > 0.05);  // it really moved
  CHECK(worst < 1e-8);
}

TEST_CASE("M_x gives each body's kinetic energy, chains of unequal link-1 length included",
          "[dynamics]") {
  // The bench's link 1s differ by up to 0.9 mm. 0.5 xd^T M_x xd must equal the bodies' own
  // kinetic energy (mass properties of the robot file, identical links), with th1, th3 shared at
  // the mean link-1 length (Model::chain_kappa). Without the per-chain terms: 1.6 % here.
  RobotConfig cfg = bench_cfg();
  cfg.chains[0].l1_m += 0.02;  // exaggerate the bench's differences
  cfg.chains[2].l1_m -= 0.015;
  double l1 = 0;
  for (const auto& ch : cfg.chains) l1 += ch.l1_m / 3;
  cfg.dynamics.inertial = minimal_inertial(cfg.mass, cfg.com, l1);
  const Model m(cfg);
  const MassConfig& ms = cfg.mass;
  const ComConfig& c = cfg.com;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Workspace ws;
  double worst = 0;
  for (const Vec3& x : task_grid(m, 5, 3)) {
    const Vec3 xd(u(rng), u(rng), 2.0 * u(rng));
    REQUIRE(m.kinematics(x, xd, ws));
    m.dynamics(ws);
    double T = 0.5 * ms.mP_kg * xd.head<2>().squaredNorm() + 0.5 * ms.IP_kgm2 * xd[2] * xd[2];
    for (int i = 0; i < 3; ++i) {
      const double a = ws.alpha[i], b = ws.beta[i];
      const double ad = ws.qd[3 * i], bd = ad + ws.qd[3 * i + 1];
      T += 0.5 * (ms.I1_kgm2 + ms.m1_kg * c.s1_m * c.s1_m) * ad * ad;
      const Vec2 v2 = cfg.chains[i].l1_m * ad * Vec2(-std::sin(a), std::cos(a)) +
                      c.s2_m * bd * Vec2(-std::sin(b), std::cos(b));
      T += 0.5 * ms.m2_kg * v2.squaredNorm() + 0.5 * ms.I2_kgm2 * bd * bd;
    }
    worst = std::max(worst, std::abs(Model::kinetic_energy(ws) - T) / T);
  }
  INFO("largest relative kinetic-energy difference " << worst);
  CHECK(worst < 1e-12);
}

TEST_CASE("per-sample model calls do not allocate", "[dynamics]") {
  const Model m(bench_cfg());
  Workspace ws;
  Vec3 x = Vec3(0.01, 0.02, 0.03);
  Vec9 q;
  m.inverse_kinematics(Vec3(0.05, 0.0, 0.1), q);
  Mat3P Y;
  const long before = g_allocs.load();
  for (int k = 0; k < 100; ++k) {
    m.forward_kinematics(Vec3(q[0], q[3], q[6]), x);
    m.kinematics(x, Vec3(0.1, 0.2, 0.3), ws);
    m.dynamics(ws);
    m.regressor_tau(ws, Vec3(1, 2, 3), Y);
    (void)m.motor_wrench(ws, Vec3(1, 1, 1));
  }
  CHECK(g_allocs.load() - before == 0);
}
