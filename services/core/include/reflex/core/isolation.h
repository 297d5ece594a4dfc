// Contact isolation and classification from the direct method's wrench (beyond the paper).
//
// Isolation. Which body explains F_ext,x? Eq. (2) maps a point force on a body through its
// contact Jacobian; for the 3-RRR the families are small:
//  - link 1 of chain i: only the active joint i feels it, tau = (p_C - A_i) x f, and
//      F_x = J_alpha_i^T tau,  J_alpha_i = row i of J_qa_x: a 1-D family (the force reaches the
//      platform as an axial force of link 2 through C_i);
//  - link 2 of chain i: power f.v_C = alpha_i' ((B_i - A_i) x f) + beta_i' ((p_C - B_i) x f), so
//      F_x = J_alpha_i^T tau_a + J_beta_i^T tau_b, a 2-D family (any force through C_i). For a
//      point p_C = B_i + s e_beta and f = f_n n_beta + f_t e_beta: tau_b = s f_n and
//      tau_a = l1 (f_n cos q_i2 + f_t sin q_i2); the implied point s must lie on the link
//      (0..l2) with |f_t| <= mu |f_n| (friction cone), which is solved in closed form;
//  - the platform: a contact on its rim pushes along the surface normal (through the origin of a
//      disc) up to the friction cone, so its line of action passes within
//      R = platform_max_radius_m ~ r_disc mu / sqrt(1 + mu^2) of the origin: |m_z| <= R |f|, a
//      2-D family (force direction and size) with a tolerance.
//  Each candidate is fitted by weighted least squares (weights 1/noise per axis, the moment's
//  noise grown by line_uncertainty_m * |f|); its cost is
//  the chi-square residual + complexity_penalty * (free parameters: 1, 2, 2) + infeasible_penalty
//  if its implied contact lies off the body. Confidence = softmax(-cost/2) over the 7
//  candidates; a best cost above unknown_cost gives "unknown".
//  Inherent ambiguity: a platform force whose line of action passes through the coupling joint
//  C_i produces exactly the wrench of some link-2 force of chain i (and one along link 2 through
//  C_i that of a link-1 force); F_ext,x alone cannot separate them, the costs tie.
//
// Classification collision vs clamping. A collision is an impact: the wrench rises from the noise
// floor to the threshold within a few samples while the robot moves. A clamp is a quasi-static
// squeeze: the wrench ramps up over tens of ms at low speed. Features at the detection sample:
//  - rise time t_r: from the last sample whose normalised magnitude max_i |F_i| / thr_i was below
//    onset_fraction to the detection (direct_ekf history);
//  - platform speed |v| = |(xd, yd)|.
//  p_clamp = sigmoid((t_r - rise_split_s) / rise_scale_s + speed_weight (speed_split - |v|) /
//  speed_scale); class = clamping if p_clamp > 0.5, confidence = max(p, 1 - p).
#pragma once

#include <array>
#include <cstdint>

#include "reflex/core/fields.h"
#include "reflex/core/model.h"

namespace reflex::core {

struct IsolationConfig {
  double noise_fraction = 0.25;          // [-] per-axis noise = this * primary threshold, (0, 1]
  double platform_max_radius_m = 0.005;  // [m] largest line-of-action distance from the platform origin, (0, 1]
  // [m] uncertainty of the estimated line of action: the moment noise grows as
  // sigma_m^2 + (line_uncertainty_m |f|)^2 (the EKF's angular acceleration lags at an impact), [0, 1].
  double line_uncertainty_m = 0.01;
  double friction_coefficient = 0.5;     // [-] mu of a link contact, [0, 10]
  double link_margin_m = 0.03;           // [m] implied point may lie this far beyond a link end, [0, 1]
  double complexity_penalty = 2.0;       // [-] cost per free parameter, [0, 1000]
  double infeasible_penalty = 16.0;      // [-] cost if the implied contact is off the body, [0, 1000]
  double unknown_cost = 40.0;            // [-] best cost above this: body "unknown", (0, 1e4]
};

struct ClassifierConfig {
  // Defaults tuned on the simulation's four contact scenarios (75 N/mm contact stiffness,
  // collisions at 0.45 m/s rise in 1 ms, the elbow clamp at 0.2 m/s in 3 ms): see the report.
  double onset_fraction = 0.35;   // [-] of the threshold: rise is timed from below this, (0, 1)
  double rise_split_s = 0.002;    // [s] rise time where both classes are equally likely, (0, 1]
  double rise_scale_s = 0.0007;   // [s] logistic width of the rise-time feature, (0, 1]
  double speed_split_mps = 0.3;   // [m/s] platform speed where the speed feature is neutral, [0, 10]
  double speed_scale_mps = 0.08;  // [m/s] logistic width of the speed feature, (0, 10]
  double speed_weight = 1.0;      // [-] weight of the speed feature, [0, 100] (0: rise time only)
};

// The keys of the detector's `isolation:` and `classification:` blocks (fields.h).
template <class V>
void visit_fields(V& v, IsolationConfig& c) {
  using fields::closed;
  using fields::open_closed;
  v.field("noise_fraction", c.noise_fraction, {"-", open_closed(0, 1), "per-axis noise weighting the fit = this * direct_ekf threshold"});
  v.field("platform_max_radius_m", c.platform_max_radius_m,
          {"m", open_closed(0, 1), "largest line-of-action distance from the platform origin (disc r * mu / sqrt(1 + mu^2))"});
  v.field("line_uncertainty_m", c.line_uncertainty_m,
          {"m", closed(0, 1), "moment noise grows by this * |f| (EKF angular-acceleration lag at impact)"});
  v.field("friction_coefficient", c.friction_coefficient, {"-", closed(0, 10), "tangential / normal force allowed at a link contact"});
  v.field("link_margin_m", c.link_margin_m, {"m", closed(0, 1), "implied contact point may lie this far beyond a link end"});
  v.field("complexity_penalty", c.complexity_penalty, {"-", closed(0, 1e3), "cost per free parameter (platform 2, link 2 2, link 1 1)"});
  v.field("infeasible_penalty", c.infeasible_penalty, {"-", closed(0, 1e3), "cost if the implied contact point is off the body"});
  v.field("unknown_cost", c.unknown_cost, {"-", open_closed(0, 1e4), "best cost above this: body \"unknown\""});
}
template <class V>
void visit_fields(V& v, ClassifierConfig& c) {
  using fields::closed;
  using fields::open_closed;
  v.field("onset_fraction", c.onset_fraction, {"-", fields::open(0, 1), "of the threshold: the rise is timed from the last sample below it"});
  v.field("rise_split_s", c.rise_split_s, {"s", open_closed(0, 1), "rise time where collision and clamping are equally likely"});
  v.field("rise_scale_s", c.rise_scale_s, {"s", open_closed(0, 1), "logistic width of the rise-time feature"});
  v.field("speed_split_mps", c.speed_split_mps, {"m/s", closed(0, 10), "platform speed where the speed feature is neutral"});
  v.field("speed_scale_mps", c.speed_scale_mps, {"m/s", open_closed(0, 10), "logistic width of the speed feature"});
  v.field("speed_weight", c.speed_weight, {"-", closed(0, 100), "weight of the speed feature (0: rise time only)"});
}

constexpr int kNumCandidates = 1 + 2 * kNumChains;  // platform, link 1 x3, link 2 x3

struct IsolationResult {
  bool known = false;          // false: "unknown"
  BodyRef body{};              // best candidate
  int candidate = 0;           // 0 platform, 1 + i link 1 of chain i, 4 + i link 2 of chain i
  double confidence = 0.0;     // [0..1] softmax weight of the best candidate
  std::array<double, kNumCandidates> cost{};  // [-] per candidate
  double implied_s_m = 0.0;    // [m] link 2: implied point along the link from B_i; platform:
                               // distance of the line of action from the origin; link 1: 0
  std::array<double, kNumChains> link2_s_m{};  // [m] implied point of each link-2 candidate
};

// "platform", "chain<i>_link<j>" (i, j 1-based) or "unknown"; static strings.
const char* body_name(const IsolationResult& r);
const char* candidate_name(int candidate);

class Isolator {
 public:
  // noise_N_N_Nm: per-axis noise of the wrench estimate [N, N, Nm], each > 0.
  Isolator(const Model& model, const IsolationConfig& cfg, const Vec3& noise_N_N_Nm);
  // ws after kinematics() at the sample; F_x the estimated external wrench. No allocation.
  void isolate(const Workspace& ws, const Vec3& F_x, IsolationResult& out) const;

 private:
  const Model& model_;
  IsolationConfig cfg_;
  Vec3 w_;  // 1 / noise
};

enum class ContactClass : int { kCollision = 0, kClamping = 1 };
const char* class_name(ContactClass c);

struct ClassResult {
  ContactClass cls = ContactClass::kCollision;
  double confidence = 0.5;   // [0.5..1]
  double p_clamp = 0.5;      // [0..1]
  double rise_time_s = 0.0;  // [s] feature
  double speed_mps = 0.0;    // [m/s] feature
};

// Keeps the normalised magnitude history of one wrench stream (fixed ring buffer).
class ContactClassifier {
 public:
  static constexpr int kHistory = 512;  // samples (0.5 s at 1 kHz); longer rises saturate
  explicit ContactClassifier(const ClassifierConfig& cfg = {}) : cfg_(cfg) {}
  void reset() { n_ = 0; head_ = 0; }
  // Every sample: normalised magnitude max_i |F_i| / thr_i of the stream at time t_s [s].
  void push(double t_s, double normalised);
  // At a detection at time t_s with platform velocity xd.
  ClassResult classify(double t_s, const Vec3& xd) const;

 private:
  ClassifierConfig cfg_;
  std::array<double, kHistory> t_{};
  std::array<double, kHistory> v_{};
  int n_ = 0;
  int head_ = 0;  // next write index
};

}  // namespace reflex::core
