#include <catch2/catch.hpp>

#include <cmath>

#include "reflex/core/detector.h"
#include "detector_synth.h"

using namespace reflex::core;

namespace {
struct Run {
  Model model{RobotConfig::imes_bench()};
  Workspace ws;
  DetectorConfig cfg;
  std::unique_ptr<Detector> det;
  DetectorOutput out;
  explicit Run(const DetectorConfig& c = {}) : cfg(c) { det = std::make_unique<Detector>(model, cfg); }
  DetectorStatus step(int k, const Vec3& F) {
    return det->step(synth::input(model, ws, 1000LL * k, synth::traj(k * 1e-3), F), out);
  }
};
}  // namespace

TEST_CASE("detector: method bank names and primary", "[detector]") {
  Run r;
  REQUIRE(r.det->num_methods() == 7);
  REQUIRE(r.det->method_name(0) == "direct_ekf");
  REQUIRE(r.det->method_name(1) == "direct_numeric");
  REQUIRE(r.det->method_name(2) == "mo_k20");
  REQUIRE(r.det->method_name(4) == "mo_k135");
  REQUIRE(r.det->method_name(6) == "mo_k500");
  REQUIRE(r.det->primary_index() == 0);
  REQUIRE(mo_method_name(12.5) == "mo_k12.5");
}

TEST_CASE("detector: config validation names the key", "[detector]") {
  DetectorConfig c;
  c.thresholds.erase("mo_k135");
  REQUIRE_THROWS_WITH(validate_detector_config(c), Catch::Contains("thresholds.mo_k135"));
  c = DetectorConfig{};
  c.primary_method = "mo_k7";
  REQUIRE_THROWS_WITH(validate_detector_config(c), Catch::Contains("primary_method"));
  c = DetectorConfig{};
  c.thresholds["direct_ekf"][2] = 0.0;
  REQUIRE_THROWS_WITH(validate_detector_config(c), Catch::Contains("thresholds.direct_ekf"));
  REQUIRE_NOTHROW(validate_detector_config(DetectorConfig{}));
}

TEST_CASE("detector: step force, direct method at once, each MO after its first-order lag",
          "[detector]") {
  Run r;
  const int k_step = 300;
  const Vec3 F(60.0, 0.0, 0.0);
  std::array<int, kMaxMethods> first{};
  first.fill(-1);
  for (int k = 0; k < k_step + 400; ++k) {
    REQUIRE(r.step(k, k >= k_step ? F : Vec3::Zero()) == DetectorStatus::kOk);
    for (int i = 0; i < r.det->num_methods(); ++i) {
      if (k < k_step) REQUIRE(!r.out.m[i].detected);
      if (r.out.m[i].detected) {
        REQUIRE(first[i] < 0);  // one detection per episode
        first[i] = k;
        REQUIRE(r.out.m[i].axis == 0);
      }
      if (r.out.m[i].event) {  // completed isolation_delay_s (5 ms) later, describing sample k
        REQUIRE(k == first[i] + 5);
        REQUIRE(r.out.m[i].event_tag == 0);
        REQUIRE(r.out.m[i].event_utime_us == 1000LL * first[i]);
        REQUIRE(r.out.m[i].event_axis == 0);
      }
    }
  }
  REQUIRE(first[kMethodDirectEkf] == k_step);
  REQUIRE(first[kMethodDirectNumeric] == k_step);
  // MO: |F^| = F (1 - exp(-k t)) crosses thr at t* = -ln(1 - thr/F) / k (trapezoid: -0.5 ms).
  const double gains[] = {20, 100, 135, 200};
  const double thr[] = {13, 22, 29, 43};
  for (int g = 0; g < 4; ++g) {
    CAPTURE(gains[g]);
    const double t_star = -std::log(1.0 - thr[g] / F[0]) / gains[g] - 0.5e-3;
    const double t_det = (first[2 + g] - k_step) * 1e-3;
    REQUIRE(t_det >= t_star - 1e-4);
    REQUIRE(t_det <= t_star + 1.0e-3 + 1e-4);
  }
  REQUIRE(first[6] == -1);  // mo_k500: threshold 108 N > 60 N, never
}

TEST_CASE("detector: contact episodes re-arm after episode_clear_s below threshold", "[detector]") {
  DetectorConfig c;
  c.episode_clear_s = 0.05;
  Run r(c);
  int events = 0;
  for (int k = 0; k < 600; ++k) {
    // Two 20 ms pulses 30 ms apart (one episode), then one more 200 ms later (a second episode).
    const bool on = (k >= 100 && k < 120) || (k >= 150 && k < 170) || (k >= 400 && k < 420);
    r.step(k, on ? Vec3(0.0, 20.0, 0.0) : Vec3::Zero());
    if (r.out.m[kMethodDirectEkf].detected) {
      ++events;
      REQUIRE((k == 100 || k == 400));
      REQUIRE(r.out.m[kMethodDirectEkf].axis == 1);
    }
  }
  REQUIRE(events == 2);
}

TEST_CASE("detector: isolation and class ride on the event", "[detector]") {
  Run r;
  const int k_step = 250;
  // A normal force on a link 2 at s from B_i (J^T f, eq. 2); pick a chain / point whose platform
  // line of action misses the origin by > 4 cm (else it is also a platform force, see isolation.h).
  auto wrench_at = [&](int k, int chain, double s_m) {
    const synth::State st = synth::traj(k * 1e-3);
    REQUIRE(r.model.kinematics(st.x, st.xd, r.ws));
    const double th = r.ws.beta[chain] + 1.5707963;
    const Mat3 J = r.model.contact_jacobian(r.ws, BodyRef{BodyRef::kLink2, chain}, Vec2(s_m, 0.0));
    return Vec3(J.transpose() * Vec3(50.0 * std::cos(th), 50.0 * std::sin(th), 0.0));
  };
  int chain = -1;
  double s_m = 0.0;
  for (int i = 0; i < 3 && chain < 0; ++i)
    for (double s : {0.3, 0.45, 0.15}) {
      const Vec3 F = wrench_at(k_step, i, s);
      if (std::abs(F[2]) > 0.04 * F.head<2>().norm()) {
        chain = i;
        s_m = s;
        break;
      }
    }
  REQUIRE(chain >= 0);
  const std::string expect = "chain" + std::to_string(chain + 1) + "_link2";
  bool seen = false;
  for (int k = 0; k < k_step + 10; ++k) {
    r.step(k, k >= k_step ? wrench_at(k, chain, s_m) : Vec3::Zero());
    if (r.out.m[kMethodDirectEkf].event) {
      seen = true;
      REQUIRE(k == k_step + 5);
      REQUIRE(r.out.m[kMethodDirectEkf].event_utime_us == 1000LL * k_step);
      REQUIRE(std::string(body_name(r.out.m[kMethodDirectEkf].isolation)) == expect);
      REQUIRE(r.out.m[kMethodDirectEkf].classification.cls == ContactClass::kCollision);
    }
  }
  REQUIRE(seen);
}

TEST_CASE("detector: non-finite input and unreachable pose give NaN wrenches, no events",
          "[detector]") {
  Run r;
  for (int k = 0; k < 50; ++k) r.step(k, Vec3::Zero());
  DetectorInput in = synth::input(r.model, r.ws, 50000, synth::traj(0.05), Vec3::Zero());
  in.xdd_ekf[1] = NAN;
  REQUIRE(r.det->step(in, r.out) == DetectorStatus::kNonFinite);
  for (int i = 0; i < r.out.n_methods; ++i) {
    REQUIRE(std::isnan(r.out.m[i].wrench[0]));
    REQUIRE(!r.out.m[i].event);
  }
  REQUIRE(r.out.n_events == 0);
  in = synth::input(r.model, r.ws, 51000, synth::traj(0.051), Vec3::Zero());
  in.x_E = Vec3(3.0, 0.0, 0.0);  // far outside the workspace
  REQUIRE(r.det->step(in, r.out) == DetectorStatus::kKinematics);
  REQUIRE(std::isnan(r.out.m[2].wrench[2]));
  // Same utime again: ignored.
  REQUIRE(r.det->step(in, r.out) == DetectorStatus::kTimeOrder);
  // Recovers; the MO bank restarted (first sample after the restart returns zero).
  REQUIRE(r.step(52, Vec3::Zero()) == DetectorStatus::kOk);
  REQUIRE(r.out.m[2].wrench.norm() == 0.0);
  REQUIRE(r.out.m[0].wrench.norm() < 1e-6);
}

TEST_CASE("detector: method names a bank can produce", "[detector]") {
  for (const char* ok : {"direct_ekf", "direct_numeric", "mo_k135", "mo_k12.5", "mo_k20", "mo_k10000"})
    CHECK(is_method_name(ok));
  // typos, other spellings of a gain, gains outside (0, kMaxMoGainPerS]
  for (const char* bad : {"", "direct_ekff", "Direct_ekf", "mo_k", "mo_kabc", "mo_k135.0", "mo_k 135",
                          "mo_k135x", "mo_k0", "mo_k-20", "mo_k1e+05", "mo_k20000", "mo_kinf",
                          "mo_knan", "mo_k0x10", "mok135"})
    CHECK_FALSE(is_method_name(bad));
  // every name the bank builds passes
  DetectorConfig c;
  for (const auto& n : method_names(c)) CHECK(is_method_name(n));
}

TEST_CASE("detector: every numeric key has an upper bound", "[detector]") {
  // (key, setter of a value above its bound): each is refused naming the key
  struct Case {
    const char* key;
    void (*set)(DetectorConfig&);
  };
  const Case cases[] = {
      {"episode_clear_s", [](DetectorConfig& c) { c.episode_clear_s = 1e300; }},
      {"max_dt_s", [](DetectorConfig& c) { c.max_dt_s = 2.0; }},
      {"coulomb_smoothing_radps", [](DetectorConfig& c) { c.coulomb_smoothing_radps = 11.0; }},
      {"isolation_delay_s", [](DetectorConfig& c) { c.isolation_delay_s = 0.06; }},
      {"mo_gains_per_s", [](DetectorConfig& c) {
         c.mo_gains_per_s = {2e4};
         c.thresholds = {{"direct_ekf", Vec3(1, 1, 1)}, {"direct_numeric", Vec3(1, 1, 1)},
                         {"mo_k20000", Vec3(1, 1, 1)}};
       }},
      {"thresholds.direct_ekf", [](DetectorConfig& c) { c.thresholds["direct_ekf"][0] = 1e10; }},
      {"isolation.noise_fraction", [](DetectorConfig& c) { c.isolation.noise_fraction = 1.5; }},
      {"isolation.platform_max_radius_m", [](DetectorConfig& c) { c.isolation.platform_max_radius_m = 2; }},
      {"isolation.line_uncertainty_m", [](DetectorConfig& c) { c.isolation.line_uncertainty_m = 2; }},
      {"isolation.friction_coefficient", [](DetectorConfig& c) { c.isolation.friction_coefficient = 20; }},
      {"isolation.link_margin_m", [](DetectorConfig& c) { c.isolation.link_margin_m = 2; }},
      {"isolation.complexity_penalty", [](DetectorConfig& c) { c.isolation.complexity_penalty = 2e3; }},
      {"isolation.infeasible_penalty", [](DetectorConfig& c) { c.isolation.infeasible_penalty = 2e3; }},
      {"isolation.unknown_cost", [](DetectorConfig& c) { c.isolation.unknown_cost = 2e4; }},
      {"classification.onset_fraction", [](DetectorConfig& c) { c.classification.onset_fraction = 1; }},
      {"classification.rise_split_s", [](DetectorConfig& c) { c.classification.rise_split_s = 2; }},
      {"classification.rise_scale_s", [](DetectorConfig& c) { c.classification.rise_scale_s = 2; }},
      {"classification.speed_split_mps", [](DetectorConfig& c) { c.classification.speed_split_mps = 20; }},
      {"classification.speed_scale_mps", [](DetectorConfig& c) { c.classification.speed_scale_mps = 20; }},
      {"classification.speed_weight", [](DetectorConfig& c) { c.classification.speed_weight = 200; }},
  };
  for (const Case& k : cases) {
    DetectorConfig c;
    k.set(c);
    INFO(k.key);
    REQUIRE_THROWS_WITH(validate_detector_config(c), Catch::Contains(std::string("'") + k.key + "'"));
  }
  // the bounds themselves are accepted (closed upper ends)
  DetectorConfig c;
  c.episode_clear_s = 10.0;
  c.max_dt_s = 1.0;
  c.thresholds["direct_ekf"] = Vec3(kMaxThreshold, kMaxThreshold, kMaxThreshold);
  REQUIRE_NOTHROW(validate_detector_config(c));
}
