// Kinematics of the 3-RRR model: IK/FK round trip, singularity status, Jacobians and their
// time derivatives against central finite differences, contact Jacobian against virtual work.
#include <catch2/catch.hpp>

#include <random>

#include "test_util.h"

using namespace reflex::core;
using reflex::core::testing::rel_err;
using reflex::core::testing::task_grid;

namespace {
Model bench() { return Model(RobotConfig::imes_bench()); }
Vec3 active(const Vec9& q) { return Vec3(q[0], q[3], q[6]); }
}  // namespace

TEST_CASE("task grid covers the workspace", "[kinematics]") {
  const Model m = bench();
  const auto grid = task_grid(m);
  INFO("grid points within limits: " << grid.size());
  CHECK(grid.size() > 200);
}

TEST_CASE("IK gives the configured elbow and closes every loop", "[kinematics]") {
  const Model m = bench();
  Workspace ws;
  for (const Vec3& x : task_grid(m)) {
    REQUIRE(m.kinematics(x, Vec3::Zero(), ws));
    for (int i = 0; i < kNumChains; ++i) {
      const ChainConfig& ch = m.config().chains[i];
      CHECK(std::sin(ws.q[3 * i + 1]) * ch.elbow > 0);
      // A + l1 e(alpha) + l2 e(beta) = p + R(phi) c_i, and phi = beta + q_i3
      const double a = ch.base_angle_rad + ws.q[3 * i], b = a + ws.q[3 * i + 1];
      const Vec2 C = ch.base_m + ch.l1_m * Vec2(std::cos(a), std::sin(a)) +
                     ch.l2_m * Vec2(std::cos(b), std::sin(b));
      CHECK((C - ws.C[i]).norm() < 1e-12);
      CHECK(std::abs(std::remainder(b + ws.q[3 * i + 2] - x[2], 2 * M_PI)) < 1e-12);
    }
  }
}

TEST_CASE("IK then FK round trip over the task space", "[kinematics]") {
  const Model m = bench();
  Vec9 q;
  double max_pos = 0, max_rot = 0;
  int max_it = 0;
  for (const Vec3& x : task_grid(m)) {
    REQUIRE(m.inverse_kinematics(x, q) == IkStatus::kOk);
    Vec3 xs = x + Vec3(0.01, -0.01, 2.0 * kDegToRad);  // seed: a previous sample nearby
    int it = 0;
    REQUIRE(m.forward_kinematics(active(q), xs, {}, &it) == FkStatus::kConverged);
    max_pos = std::max(max_pos, (xs - x).head<2>().norm());
    max_rot = std::max(max_rot, std::abs(xs[2] - x[2]));
    max_it = std::max(max_it, it);
  }
  INFO("max position error " << max_pos << " m, rotation " << max_rot << " rad, iterations " << max_it);
  CHECK(max_pos < 1e-10);
  CHECK(max_rot < 1e-10);
  CHECK(max_it <= 8);
}

TEST_CASE("FK near a direct-kinematics singularity reports it", "[kinematics]") {
  const Model m = bench();
  Workspace ws;
  // Scan the platform angle at the centre for the pose where the link-2 lines become concurrent.
  double best = 1e9, best_phi = 0;
  for (double phi = -170 * kDegToRad; phi < 170 * kDegToRad; phi += 0.05 * kDegToRad) {
    if (!m.kinematics(Vec3(0, 0, phi), Vec3::Zero(), ws)) continue;
    if (ws.det_dk < best) { best = ws.det_dk; best_phi = phi; }
  }
  INFO("min det_dk " << best << " at phi " << best_phi / kDegToRad << " deg");
  REQUIRE(best < 0.02);
  REQUIRE(m.kinematics(Vec3(0, 0, best_phi), Vec3::Zero(), ws));
  CHECK_FALSE(m.within_limits(ws));
  Vec3 x = Vec3(0.0, 0.0, best_phi);
  const Vec3 before = x;
  const FkStatus s = m.forward_kinematics(Vec3(ws.q[0], ws.q[3], ws.q[6]), x);
  CHECK(s == FkStatus::kNearSingular);
  CHECK(x == before);  // no garbage written
}

TEST_CASE("FK of unreachable joint angles does not converge and leaves the seed", "[kinematics]") {
  const Model m = bench();
  Vec3 x = Vec3::Zero();
  const FkStatus s = m.forward_kinematics(Vec3(150 * kDegToRad, -35 * kDegToRad, 150 * kDegToRad), x);
  CHECK(s != FkStatus::kConverged);
  CHECK(x == Vec3::Zero());
}

TEST_CASE("Jacobians and their time derivatives match central finite differences", "[kinematics]") {
  const Model m = bench();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Workspace ws, wp, wm;
  double worst_J = 0, worst_Jd = 0, worst_Ja = 0;
  const double h = 1e-6;
  for (const Vec3& x : task_grid(m, 7, 3)) {
    const Vec3 xd(u(rng), u(rng), 3.0 * u(rng));
    REQUIRE(m.kinematics(x, xd, ws));
    Mat93 J_fd;
    for (int k = 0; k < 3; ++k) {
      Vec3 dx = Vec3::Zero();
      dx[k] = h;
      Vec9 qp, qm;
      m.inverse_kinematics(x + dx, qp);
      m.inverse_kinematics(x - dx, qm);
      J_fd.col(k) = (qp - qm) / (2 * h);
    }
    worst_J = std::max(worst_J, rel_err(ws.J_q_x, J_fd));
    Mat3 Ja_fd;
    for (int i = 0; i < 3; ++i) Ja_fd.row(i) = J_fd.row(3 * i);
    worst_Ja = std::max(worst_Ja, rel_err(ws.J_qa_x, Ja_fd));
    REQUIRE(m.kinematics(x + h * xd, xd, wp));
    REQUIRE(m.kinematics(x - h * xd, xd, wm));
    const Mat93 Jd_fd = (wp.J_q_x - wm.J_q_x) / (2 * h);
    worst_Jd = std::max(worst_Jd, rel_err(ws.Jd_q_x, Jd_fd));
    CHECK(rel_err(ws.Jd_qa_x, (wp.J_qa_x - wm.J_qa_x) / (2 * h)) < 1e-6);
    CHECK(rel_err(ws.qd, J_fd * xd) < 1e-6);
  }
  INFO("worst relative errors: J_q_x " << worst_J << ", J_qa_x " << worst_Ja << ", Jd_q_x " << worst_Jd);
  CHECK(worst_J < 1e-6);
  CHECK(worst_Ja < 1e-6);
  CHECK(worst_Jd < 1e-6);
}

TEST_CASE("J_x_qa solved from the LU inverts J_qa_x", "[kinematics]") {
  const Model m = bench();
  Workspace ws;
  const Vec3 xd(0.3, -0.2, 0.5);
  REQUIRE(m.kinematics(Vec3(0.1, -0.05, 0.1), xd, ws));
  const Vec3 qd_a = ws.J_qa_x * xd;
  CHECK((ws.lu_J_qa_x.solve(qd_a) - xd).norm() < 1e-12);
}

TEST_CASE("contact Jacobian agrees with virtual work", "[kinematics]") {
  const Model m = bench();
  Workspace ws, wp, wm;
  const double h = 1e-6;
  const BodyRef bodies[] = {{BodyRef::kPlatform, 0}, {BodyRef::kLink1, 0}, {BodyRef::kLink1, 2},
                            {BodyRef::kLink2, 1}, {BodyRef::kLink2, 2}};
  const Vec2 point(0.23, 0.02);
  const Vec2 f(12.0, -30.0);
  const double moment = 0.7;
  for (const Vec3& x : task_grid(m, 5, 3)) {
    REQUIRE(m.kinematics(x, Vec3::Zero(), ws));
    for (const BodyRef& b : bodies) {
      const Mat3 J = m.contact_jacobian(ws, b, point);
      const Vec3 F_x = J.transpose() * Vec3(f.x(), f.y(), moment);  // eq. (2)
      for (int k = 0; k < 3; ++k) {
        Vec3 dx = Vec3::Zero();
        dx[k] = h;
        REQUIRE(m.kinematics(x + dx, Vec3::Zero(), wp));
        REQUIRE(m.kinematics(x - dx, Vec3::Zero(), wm));
        const Vec2 dP = (m.point_world(wp, b, point) - m.point_world(wm, b, point)) / (2 * h);
        auto body_angle = [&](const Workspace& w) {
          return b.kind == BodyRef::kLink1 ? w.alpha[b.chain]
                 : b.kind == BodyRef::kLink2 ? w.beta[b.chain] : w.x[2];
        };
        const double dth = (body_angle(wp) - body_angle(wm)) / (2 * h);
        // virtual work: F_x . dx = f . dP + m dtheta
        const double W_body = f.dot(dP) + moment * dth;
        CHECK(F_x[k] == Approx(W_body).epsilon(1e-6).margin(1e-6));
      }
    }
  }
}
