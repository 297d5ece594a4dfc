#include "reflex/core/trajectory.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "reflex/core/sensor_model.h"

namespace reflex::core {

namespace {
constexpr double kPi = 3.14159265358979323846;
}  // namespace

void smoothstep(double u, double& s, double& sd, double& sdd) {
  if (u <= 0.0) { s = sd = sdd = 0.0; return; }
  if (u >= 1.0) { s = 1.0; sd = sdd = 0.0; return; }
  const double u2 = u * u, u3 = u2 * u;
  s = u3 * (10.0 - 15.0 * u + 6.0 * u2);
  sd = 30.0 * u2 * (1.0 - 2.0 * u + u2);
  sdd = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2);
}

P2PMove::P2PMove(const Vec3& x0, const Vec3& x1, const MotionLimits& lim)
    : x0_(x0), d_(x1 - x0), x1_(x1) {
  const double L = d_.head<2>().norm(), ang = std::abs(d_[kPhi]);
  double V = 1e300, A = 1e300;
  if (L > 1e-12) { V = std::min(V, lim.max_speed_mps / L); A = std::min(A, lim.max_accel_mps2 / L); }
  if (ang > 1e-12) { V = std::min(V, lim.max_rate_radps / ang); A = std::min(A, lim.max_angacc_radps2 / ang); }
  if (V > 1e299) return;  // no motion: duration 0
  // Accelerating over Ta = 2V/A covers V^2/A of the unit path; without room to cruise, lower V.
  if (2.0 * V * V / A > 1.0) V = std::sqrt(A / 2.0);
  A_ = A;
  V_ = V;
  Ta_ = 2.0 * V / A;
  Tc_ = std::max(0.0, (1.0 - 2.0 * V * V / A) / V);
  T_ = 2.0 * Ta_ + Tc_;
}

void P2PMove::profile(double t, double& s, double& sd, double& sdd) const {
  auto ramp = [this](double tau, double& p, double& v, double& a) {
    const double w = 2.0 * kPi / Ta_;
    const double sn = std::sin(0.5 * w * tau);
    a = A_ * sn * sn;
    v = A_ * (0.5 * tau - std::sin(w * tau) / (2.0 * w));
    p = A_ * (0.25 * tau * tau + (std::cos(w * tau) - 1.0) / (2.0 * w * w));
  };
  if (T_ <= 0.0 || t >= T_) { s = 1.0; sd = sdd = 0.0; return; }
  if (t <= 0.0) { s = sd = sdd = 0.0; return; }
  if (t < Ta_) { ramp(t, s, sd, sdd); return; }
  const double s_acc = V_ * V_ / A_;
  if (t < Ta_ + Tc_) { s = s_acc + V_ * (t - Ta_); sd = V_; sdd = 0.0; return; }
  double p, v, a;
  ramp(T_ - t, p, v, a);
  s = 1.0 - p;
  sd = v;
  sdd = -a;
}

void P2PMove::eval(double t, TrajectorySample& out) const {
  double s, sd, sdd;
  profile(t, s, sd, sdd);
  out.x = x0_ + s * d_;
  out.xd = sd * d_;
  out.xdd = sdd * d_;
}

WaypointTrajectory::WaypointTrajectory(const std::vector<Vec3>& wp, const MotionLimits& lim,
                                       bool closed, int laps, double dwell_s,
                                       double start_dwell_s) {
  double t = 0.0;
  auto add_dwell = [&](const Vec3& x, double d) {
    if (d <= 0.0) return;
    pieces_.push_back({t, true, P2PMove(), x});
    t += d;
  };
  if (wp.empty()) return;
  add_dwell(wp[0], start_dwell_s);
  const std::size_t n = wp.size();
  for (int lap = 0; lap < std::max(1, laps); ++lap) {
    const std::size_t segs = closed ? n : n - 1;
    for (std::size_t i = 0; i < segs; ++i) {
      const Vec3& a = wp[i];
      const Vec3& b = wp[(i + 1) % n];
      P2PMove m(a, b, lim);
      pieces_.push_back({t, false, m, b});
      t += m.duration();
      add_dwell(b, dwell_s);
    }
    if (!closed) break;
  }
  if (pieces_.empty()) pieces_.push_back({0.0, true, P2PMove(), wp[0]});
  T_ = t;
}

void WaypointTrajectory::eval(double t, TrajectorySample& s) const {
  // Last piece starting at or before t.
  auto it = std::upper_bound(pieces_.begin(), pieces_.end(), t,
                             [](double v, const Piece& p) { return v < p.t0; });
  const Piece& p = (it == pieces_.begin()) ? pieces_.front() : *(it - 1);
  if (p.dwell || t >= T_) {
    s.x = (t >= T_) ? pieces_.back().x : p.x;
    s.xd.setZero();
    s.xdd.setZero();
    return;
  }
  p.move.eval(t - p.t0, s);
}

FourierTrajectory::FourierTrajectory(const FourierConfig& cfg, const MotionLimits& lim) : cfg_(cfg) {
  if (!cfg.sin_coeffs.empty() || !cfg.cos_coeffs.empty()) {
    // Explicit (optimised) coefficients: no rescaling, the caller checks the limits.
    a_ = cfg.sin_coeffs;
    b_ = cfg.cos_coeffs;
    b_.resize(a_.size(), Vec3::Zero());
    cfg_.harmonics = static_cast<int>(a_.size());
    return;
  }
  Rng rng(derive_seed(cfg.seed, 0xF0F0));
  const int H = std::max(1, cfg.harmonics);
  a_.assign(H, Vec3::Zero());
  b_.assign(H, Vec3::Zero());
  for (int k = 0; k < H; ++k)
    for (int j = 0; j < 3; ++j) {
      a_[k][j] = rng.uniform(-1.0, 1.0) / (k + 1);
      b_[k][j] = rng.uniform(-1.0, 1.0) / (k + 1);
    }
  // Scale per axis to the amplitude, then translation and rotation to the rate limits, over one
  // period of the series (with a margin for the window's own contribution).
  const int N = 4000;
  const double P = 1.0 / cfg.base_frequency_hz;
  Vec3 gmax = Vec3::Zero();
  Vec3 g, gd, gdd;
  for (int i = 0; i < N; ++i) {
    series(P * i / N, g, gd, gdd);
    gmax = gmax.cwiseMax(g.cwiseAbs());
  }
  Vec3 scale;
  for (int j = 0; j < 3; ++j) scale[j] = gmax[j] > 0 ? cfg.amplitude[j] / gmax[j] : 0.0;
  double vmax = 0, amax = 0, wmax = 0, almax = 0;
  for (int i = 0; i < N; ++i) {
    series(P * i / N, g, gd, gdd);
    vmax = std::max(vmax, std::hypot(scale[0] * gd[0], scale[1] * gd[1]));
    amax = std::max(amax, std::hypot(scale[0] * gdd[0], scale[1] * gdd[1]));
    wmax = std::max(wmax, std::abs(scale[2] * gd[2]));
    almax = std::max(almax, std::abs(scale[2] * gdd[2]));
  }
  const double margin = 0.85;
  double ft = 1.0, fr = 1.0;
  if (vmax > 0) ft = std::min(ft, margin * lim.max_speed_mps / vmax);
  if (amax > 0) ft = std::min(ft, margin * lim.max_accel_mps2 / amax);
  if (wmax > 0) fr = std::min(fr, margin * lim.max_rate_radps / wmax);
  if (almax > 0) fr = std::min(fr, margin * lim.max_angacc_radps2 / almax);
  scale[0] *= ft;
  scale[1] *= ft;
  scale[2] *= fr;
  for (int k = 0; k < H; ++k) {
    a_[k] = a_[k].cwiseProduct(scale);
    b_[k] = b_[k].cwiseProduct(scale);
  }
}

void FourierTrajectory::series(double t, Vec3& g, Vec3& gd, Vec3& gdd) const {
  g.setZero();
  gd.setZero();
  gdd.setZero();
  const double w0 = 2.0 * kPi * cfg_.base_frequency_hz;
  for (std::size_t k = 0; k < a_.size(); ++k) {
    const double w = w0 * static_cast<double>(k + 1);
    const double sn = std::sin(w * t), cs = std::cos(w * t);
    g += a_[k] * sn + b_[k] * (cs - 1.0);
    gd += w * (a_[k] * cs - b_[k] * sn);
    gdd += -w * w * (a_[k] * sn + b_[k] * cs);
  }
}

void FourierTrajectory::eval(double t, TrajectorySample& s) const {
  const double T = cfg_.duration_s, r = cfg_.ramp_s;
  t = std::clamp(t, 0.0, T);
  double s1, s1d, s1dd, s2, s2d, s2dd;
  smoothstep(t / r, s1, s1d, s1dd);
  smoothstep((T - t) / r, s2, s2d, s2dd);
  const double w = s1 * s2;
  const double wd = (s1d * s2 - s1 * s2d) / r;
  const double wdd = (s1dd * s2 - 2.0 * s1d * s2d + s1 * s2dd) / (r * r);
  Vec3 g, gd, gdd;
  series(t, g, gd, gdd);
  s.x = cfg_.center + w * g;
  s.xd = wd * g + w * gd;
  s.xdd = wdd * g + 2.0 * wd * gd + w * gdd;
}

std::string check_trajectory(const Model& model, const Trajectory& traj, double dt_s) {
  Workspace ws;
  TrajectorySample s;
  const double T = traj.duration();
  const long n = static_cast<long>(std::ceil(T / dt_s));
  for (long i = 0; i <= n; ++i) {
    const double t = std::min(T, i * dt_s);
    traj.eval(t, s);
    char buf[256];
    if (!s.x.allFinite()) {
      std::snprintf(buf, sizeof buf, "trajectory is not finite at t=%.3f s", t);
      return buf;
    }
    const char* reason = "unreachable (inverse kinematics failed)";
    if (!model.kinematics(s.x, s.xd, ws) || !model.within_limits(ws, &reason)) {
      std::snprintf(buf, sizeof buf,
                    "trajectory leaves the task space at t=%.3f s, x=[%.4f m, %.4f m, %.2f deg]: %s",
                    t, s.x[0], s.x[1], s.x[2] / kDegToRad, reason ? reason : "limit");
      return buf;
    }
  }
  return "";
}

std::string check_motion_limits(const Trajectory& traj, const MotionLimits& lim, double dt_s) {
  TrajectorySample s;
  const long n = static_cast<long>(std::ceil(traj.duration() / dt_s));
  for (long i = 0; i <= n; ++i) {
    const double t = std::min(traj.duration(), i * dt_s);
    traj.eval(t, s);
    const double v = s.xd.head<2>().norm(), a = s.xdd.head<2>().norm();
    const double w = std::abs(s.xd[kPhi]), al = std::abs(s.xdd[kPhi]);
    const char* what = nullptr;
    double val = 0.0, lim_v = 0.0, unit = 1.0;
    const char* u = "";
    if (v > lim.max_speed_mps) { what = "speed"; val = v; lim_v = lim.max_speed_mps; u = "m/s"; }
    else if (a > lim.max_accel_mps2) { what = "acceleration"; val = a; lim_v = lim.max_accel_mps2; u = "m/s^2"; }
    else if (w > lim.max_rate_radps) { what = "rotation rate"; val = w; lim_v = lim.max_rate_radps; u = "deg/s"; unit = kDegToRad; }
    else if (al > lim.max_angacc_radps2) { what = "angular acceleration"; val = al; lim_v = lim.max_angacc_radps2; u = "deg/s^2"; unit = kDegToRad; }
    if (what) {
      char buf[200];
      std::snprintf(buf, sizeof buf, "trajectory exceeds the %s limit at t=%.3f s: %.4g > %.4g %s",
                    what, t, val / unit, lim_v / unit, u);
      return buf;
    }
  }
  return "";
}

void trajectory_peaks(const Trajectory& traj, double dt_s, double& v_max, double& a_max) {
  v_max = a_max = 0.0;
  TrajectorySample s;
  const long n = static_cast<long>(std::ceil(traj.duration() / dt_s));
  for (long i = 0; i <= n; ++i) {
    traj.eval(i * dt_s, s);
    v_max = std::max(v_max, s.xd.head<2>().norm());
    a_max = std::max(a_max, s.xdd.head<2>().norm());
  }
}

}  // namespace reflex::core
