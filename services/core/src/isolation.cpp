#include "reflex/core/isolation.h"

#include <algorithm>

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>

namespace reflex::core {

namespace {
constexpr const char* kCandidateNames[kNumCandidates] = {
    "platform",      "chain1_link1", "chain2_link1", "chain3_link1",
    "chain1_link2",  "chain2_link2", "chain3_link2"};
}  // namespace

const char* candidate_name(int c) {
  return (c >= 0 && c < kNumCandidates) ? kCandidateNames[c] : "unknown";
}

const char* body_name(const IsolationResult& r) {
  return r.known ? candidate_name(r.candidate) : "unknown";
}

const char* class_name(ContactClass c) {
  return c == ContactClass::kClamping ? "clamping" : "collision";
}

Isolator::Isolator(const Model& model, const IsolationConfig& cfg, const Vec3& noise)
    : model_(model), cfg_(cfg), w_(noise.cwiseInverse()) {}

void Isolator::isolate(const Workspace& ws, const Vec3& F_x, IsolationResult& out) const {
  Vec3 w = w_;
  {
    const double s_m = 1.0 / w_[2], kf = cfg_.line_uncertainty_m * std::hypot(F_x[0], F_x[1]);
    w[2] = 1.0 / std::sqrt(s_m * s_m + kf * kf);
  }
  const Vec3 Fw = w.cwiseProduct(F_x);
  const double inf = std::numeric_limits<double>::infinity();
  std::array<double, kNumCandidates> implied{};
  out.cost.fill(inf);
  out.link2_s_m.fill(inf);

  // Platform: feasible iff the line of action passes within R of the origin, |m| <= R |f|.
  {
    const double f = std::hypot(F_x[0], F_x[1]);
    const double m = std::abs(F_x[2]);
    const double R = cfg_.platform_max_radius_m;
    double r2 = 0.0;
    if (m > R * f) {
      const double s_f = 1.0 / w[0], s_m = 1.0 / w[2];
      const double e = m - R * f;
      r2 = e * e / (s_m * s_m + R * R * s_f * s_f);
    }
    out.cost[0] = r2 + 2.0 * cfg_.complexity_penalty;
    implied[0] = f > 0.0 ? m / f : inf;
  }

  for (int i = 0; i < kNumChains; ++i) {
    // Rows of J_q_x (chain-wise order): alpha_i' = row 3i, beta_i' = row 3i + row 3i+1.
    const Vec3 Ja = ws.J_q_x.row(3 * i).transpose();
    const Vec3 Jb = Ja + ws.J_q_x.row(3 * i + 1).transpose();
    const Vec3 a_w = w.cwiseProduct(Ja);
    const Vec3 b_w = w.cwiseProduct(Jb);

    // Link 1: 1-D fit along J_alpha.
    {
      const double aa = a_w.squaredNorm();
      const double tau = aa > 0.0 ? a_w.dot(Fw) / aa : 0.0;
      out.cost[1 + i] = (Fw - tau * a_w).squaredNorm() + 1.0 * cfg_.complexity_penalty;
    }
    // Link 2: 2-D fit in span{J_alpha, J_beta}, then the implied contact point.
    {
      Mat2 N;
      N << a_w.squaredNorm(), a_w.dot(b_w), a_w.dot(b_w), b_w.squaredNorm();
      const Vec2 rhs(a_w.dot(Fw), b_w.dot(Fw));
      const double det = N.determinant();
      if (!(std::abs(det) > 1e-12 * N.squaredNorm())) continue;  // degenerate chain pose
      const Vec2 tau = N.ldlt().solve(rhs);
      const double r2 = (Fw - tau[0] * a_w - tau[1] * b_w).squaredNorm();
      const double l1 = model_.config().chains[i].l1_m;
      const double l2 = model_.config().chains[i].l2_m;
      const double q2 = ws.q[3 * i + 1];
      const double c = std::cos(q2), sn = std::abs(std::sin(q2));
      const double ta = tau[0], tb = tau[1];
      // Friction ratio rho(s) = |a s - cos q2| / |sin q2|, a = tau_a / (l1 tau_b), for s in range.
      double s = 0.0, rho = 0.0;
      const double lo = -cfg_.link_margin_m, hi = l2 + cfg_.link_margin_m;
      if (!(std::abs(tb) > 1e-9 * std::abs(ta))) {
        s = 0.0;  // force through B_i: an elbow contact, consistent with link 2
      } else {
        const double a = ta / (l1 * tb);
        s = a != 0.0 ? c / a : 0.5 * (lo + hi);
        s = std::clamp(s, lo, hi);
        rho = sn > 1e-9 ? std::abs(a * s - c) / sn : (std::abs(a * s - c) > 1e-9 ? inf : 0.0);
      }
      double cost = r2 + 2.0 * cfg_.complexity_penalty;
      if (rho > cfg_.friction_coefficient) cost += cfg_.infeasible_penalty;
      out.cost[4 + i] = cost;
      implied[4 + i] = s;
      out.link2_s_m[i] = s;
    }
  }

  int best = 0;
  for (int c = 1; c < kNumCandidates; ++c)
    if (out.cost[c] < out.cost[best]) best = c;
  double z = 0.0;
  for (int c = 0; c < kNumCandidates; ++c)
    if (std::isfinite(out.cost[c])) z += std::exp(-0.5 * (out.cost[c] - out.cost[best]));
  out.candidate = best;
  out.known = std::isfinite(out.cost[best]) && out.cost[best] <= cfg_.unknown_cost;
  out.confidence = out.known && z > 0.0 ? 1.0 / z : 0.0;
  out.implied_s_m = best >= 4 ? implied[best] : (best == 0 ? implied[0] : 0.0);
  if (best == 0) {
    out.body = BodyRef{BodyRef::kPlatform, 0};
  } else if (best <= 3) {
    out.body = BodyRef{BodyRef::kLink1, best - 1};
  } else {
    out.body = BodyRef{BodyRef::kLink2, best - 4};
  }
}

void ContactClassifier::push(double t_s, double normalised) {
  t_[head_] = t_s;
  v_[head_] = normalised;
  head_ = (head_ + 1) % kHistory;
  if (n_ < kHistory) ++n_;
}

ClassResult ContactClassifier::classify(double t_s, const Vec3& xd) const {
  ClassResult r;
  // Newest backwards: the last sample below the onset level starts the rise.
  double t_onset = n_ > 0 ? t_[(head_ - n_ + kHistory) % kHistory] : t_s;
  for (int k = 1; k <= n_; ++k) {
    const int idx = (head_ - k + kHistory) % kHistory;
    if (t_[idx] > t_s) continue;
    if (!(v_[idx] >= cfg_.onset_fraction)) {
      t_onset = t_[idx];
      break;
    }
  }
  r.rise_time_s = std::max(0.0, t_s - t_onset);
  r.speed_mps = std::hypot(xd[0], xd[1]);
  const double z = (r.rise_time_s - cfg_.rise_split_s) / cfg_.rise_scale_s +
                   cfg_.speed_weight * (cfg_.speed_split_mps - r.speed_mps) / cfg_.speed_scale_mps;
  r.p_clamp = 1.0 / (1.0 + std::exp(-z));
  r.cls = r.p_clamp > 0.5 ? ContactClass::kClamping : ContactClass::kCollision;
  r.confidence = std::max(r.p_clamp, 1.0 - r.p_clamp);
  return r;
}

}  // namespace reflex::core
