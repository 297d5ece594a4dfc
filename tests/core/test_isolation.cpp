#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "reflex/core/isolation.h"
#include "detector_synth.h"

using namespace reflex::core;

namespace {
struct Case {
  BodyRef body;
  Vec2 point;    // body frame
  double angle;  // [rad] force direction relative to the body's x axis
  double min_confidence = 0.5;
};

// Wrench in platform coordinates of a point force f (world) on a body point, eq. (2).
Vec3 project(const Model& m, const Workspace& ws, const BodyRef& b, const Vec2& p, const Vec2& f) {
  const Mat3 J = m.contact_jacobian(ws, b, p);
  return J.transpose() * Vec3(f[0], f[1], 0.0);
}

double body_angle(const Workspace& ws, const BodyRef& b) {
  switch (b.kind) {
    case BodyRef::kLink1: return ws.alpha[b.chain];
    case BodyRef::kLink2: return ws.beta[b.chain];
    default: return ws.x[kPhi];
  }
}

int candidate(const BodyRef& b) {
  return b.kind == BodyRef::kPlatform ? 0 : (b.kind == BodyRef::kLink1 ? 1 : 4) + b.chain;
}
}  // namespace

TEST_CASE("isolation names the body of synthetic point forces at known points", "[isolation]") {
  const Model model(RobotConfig::imes_bench());
  Workspace ws;
  const Vec3 noise(1.875, 1.875, 0.125);  // 0.25 * (7.5 N, 7.5 N, 0.5 Nm)
  Isolator iso(model, IsolationConfig{}, noise);
  const double pi = 3.14159265358979;
  std::vector<Case> cases;
  // Platform (a force through a coupling joint C_i gives exactly the wrench of a link-2 force of
  // chain i; such lines are skipped below, no estimator can tell them apart from F_ext,x).
  // Rim of a 0.13 m disc, force along the inward normal within a friction cone of 0.12 rad.
  for (double a : {30.0, 80.0, 150.0, 200.0, 270.0, 330.0})
    for (double d : {pi, pi + 0.12, pi - 0.12})
      cases.push_back({BodyRef{BodyRef::kPlatform, 0},
                       Vec2(0.13 * std::cos(a * kDegToRad), 0.13 * std::sin(a * kDegToRad)),
                       a * kDegToRad + d});
  for (int i = 0; i < 3; ++i)
    for (double s : {0.2, 0.4})
      for (double d : {pi / 2, -pi / 2}) {
        cases.push_back({BodyRef{BodyRef::kLink1, i}, Vec2(s, 0.0), d});          // normal force
        cases.push_back({BodyRef{BodyRef::kLink2, i}, Vec2(s, 0.0), d});          // normal force
        cases.push_back({BodyRef{BodyRef::kLink2, i}, Vec2(s, 0.0), d + 0.15, 0.3});  // with friction
      }
  std::mt19937 rng(7);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (const Vec3& x : {Vec3(0.0, 0.0, 0.0), Vec3(0.05, -0.04, 0.1), Vec3(-0.08, 0.05, -0.15)}) {
    REQUIRE(model.kinematics(x, Vec3::Zero(), ws));
    int right = 0, n = 0;
    for (const Case& c : cases) {
      CAPTURE(x.transpose(), c.body.kind, c.body.chain, c.point.transpose(), c.angle);
      const double th = body_angle(ws, c.body) + c.angle;
      const Vec2 f = 40.0 * Vec2(std::cos(th), std::sin(th));
      const Vec3 F = project(model, ws, c.body, c.point, f);
      if (c.body.kind == BodyRef::kPlatform) {
        // Identifiable only if the line of action misses every coupling joint C_i (a force
        // through C_i is exactly a link-2 force of chain i): skip lines closer than 2 cm.
        const Vec2 p = model.point_world(ws, c.body, c.point);
        const Vec2 u = f.normalized();
        double dmin = 1.0;
        for (int i = 0; i < 3; ++i) {
          const Vec2 d = ws.C[i] - p;
          dmin = std::min(dmin, std::abs(u[0] * d[1] - u[1] * d[0]));
        }
        if (dmin < 0.02) continue;
      } else if (std::abs(F[2]) < 0.03 * F.head<2>().norm()) {
        continue;  // a link force whose line passes within 3 cm of the origin: a platform force
      }
      IsolationResult r;
      iso.isolate(ws, F, r);
      // Exact data: the right body, with the larger share of the confidence.
      REQUIRE(r.known);
      REQUIRE(r.candidate == candidate(c.body));
      REQUIRE(r.confidence > c.min_confidence);
      if (c.body.kind == BodyRef::kLink2 && std::abs(std::remainder(c.angle, pi)) > 1.5)
        REQUIRE(r.implied_s_m == Approx(c.point[0]).margin(1e-6));
      // With estimation noise of the assumed size: still right in most cases where the wrench
      // stands out of the noise (SNR |W F| >= 15; a force near a base joint barely reaches the
      // platform).
      if (F.cwiseQuotient(noise).norm() < 15.0) continue;
      const Vec3 Fn = F + Vec3(noise[0] * nd(rng), noise[1] * nd(rng), noise[2] * nd(rng));
      iso.isolate(ws, Fn, r);
      right += r.candidate == candidate(c.body);
      ++n;
    }
    CAPTURE(right, n);
    REQUIRE(n >= 25);
    // Lines of action through (or near) two coupling joints stay ambiguous under noise; measured
    // here 70-85 % right per pose.
    REQUIRE(right >= 0.6 * n);
    WARN("isolation with noise: " << right << " / " << n << " right at pose " << x.transpose());
  }
}

TEST_CASE("isolation: a pure moment with no force fits no single point contact", "[isolation]") {
  const Model model(RobotConfig::imes_bench());
  Workspace ws;
  REQUIRE(model.kinematics(Vec3::Zero(), Vec3::Zero(), ws));
  Isolator iso(model, IsolationConfig{}, Vec3(1.875, 1.875, 0.125));
  IsolationResult r;
  iso.isolate(ws, Vec3(0.0, 0.0, 5.0), r);
  REQUIRE(r.cost[0] > 100.0);  // the platform cannot produce it with |m| <= R |f|
}

TEST_CASE("classification: impact vs slow squeeze", "[classification]") {
  ContactClassifier c;
  // Collision: noise floor, then a jump to twice the threshold within one sample at 0.45 m/s.
  for (int k = 0; k < 100; ++k) c.push(k * 1e-3, 0.2);
  c.push(0.100, 2.0);
  ClassResult r = c.classify(0.100, Vec3(0.45, 0.0, 0.0));
  REQUIRE(r.cls == ContactClass::kCollision);
  REQUIRE(r.confidence > 0.9);
  REQUIRE(r.rise_time_s == Approx(0.001));  // from the last sample below onset (t = 99 ms)
  // Clamping: a ramp from 0 to the threshold over 60 ms at 0.02 m/s.
  c.reset();
  for (int k = 0; k <= 60; ++k) c.push(k * 1e-3, 1.01 * k / 60.0);
  r = c.classify(0.060, Vec3(0.02, 0.0, 0.0));
  REQUIRE(r.cls == ContactClass::kClamping);
  REQUIRE(r.confidence > 0.9);
  REQUIRE(r.rise_time_s == Approx(0.060 - 0.020).margin(1.5e-3));
}
