#include "reflex/calib/trajectory.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "reflex/calib/signal.h"

namespace reflex::calib {

namespace {

// A Newton solution counts only if it is the robot's assembly mode: the closed-form IK of the
// pose (with the configured elbows) must give back the measured active angles.
bool fk_from(const core::Model& model, const core::Vec3& q_a, core::Vec3& x) {
  if (model.forward_kinematics(q_a, x) != core::FkStatus::kConverged) return false;
  core::Vec9 q;
  if (model.inverse_kinematics(x, q) != core::IkStatus::kOk) return false;
  for (int c = 0; c < core::kNumChains; ++c) {
    const double d = std::remainder(q[3 * c] - q_a[c], 2.0 * M_PI);
    if (std::abs(d) > 1e-6) return false;
  }
  return true;
}

}  // namespace

bool robust_forward_kinematics(const core::Model& model, const core::Vec3& q_a, bool use_seed,
                               core::Vec3& x_inout) {
  core::Vec3 x = x_inout;
  if (use_seed && fk_from(model, q_a, x)) {
    x_inout = x;
    return true;
  }
  // Seeds: home, then a coarse grid over the task space (radius up to max_radius, phi up to
  // max_phi), nearest to home first.
  const core::RobotConfig& c = model.config();
  const double r = c.limits.max_radius_m, ph = c.limits.max_phi_rad;
  const double fr[] = {0.0, 0.5, -0.5, 1.0, -1.0};
  for (double fphi : fr)
    for (double fx : fr)
      for (double fy : fr) {
        x = c.home_x + core::Vec3(fx * r * 0.7, fy * r * 0.7, fphi * ph * 0.9);
        if (fk_from(model, q_a, x)) {
          x_inout = x;
          return true;
        }
      }
  return false;
}

PlatformTrajectory platform_trajectory(const core::Model& model,
                                       const std::vector<JointSample>& joints,
                                       const TrajectoryOptions& opt) {
  const std::size_t n = joints.size();
  if (n < 10) throw CalibError("too few joint samples on REFLEX_JOINTS: " + std::to_string(n));
  std::vector<double> dts(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i)
    dts[i] = 1e-6 * static_cast<double>(joints[i + 1].utime - joints[i].utime);
  std::vector<double> sorted = dts;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double h = sorted[sorted.size() / 2];
  if (!(h > 0.0)) throw CalibError("REFLEX_JOINTS utimes do not increase");
  // Place every sample on the uniform grid t0 + k h; bridge short gaps.
  const std::int64_t t0 = joints.front().utime;
  const std::size_t m =
      static_cast<std::size_t>(std::llround(1e-6 * static_cast<double>(joints.back().utime - t0) / h)) + 1;
  std::vector<int> src(m, -1);
  for (std::size_t i = 0; i < n; ++i) {
    const double k = 1e-6 * static_cast<double>(joints[i].utime - t0) / h;
    const long kr = std::lround(k);
    if (std::abs(k - static_cast<double>(kr)) > opt.max_jitter) {
      std::ostringstream s;
      s << "REFLEX_JOINTS is not uniformly sampled: sample " << i << " (utime " << joints[i].utime
        << ") is " << std::abs(k - static_cast<double>(kr)) * h * 1e3 << " ms off the "
        << h * 1e3 << " ms grid";
      throw CalibError(s.str());
    }
    if (kr >= 0 && static_cast<std::size_t>(kr) < m && src[kr] < 0) src[kr] = static_cast<int>(i);
  }
  std::vector<char> valid(m, 1);
  std::size_t n_missing = 0;
  const long guard = std::lround(opt.gap_guard_s / h);
  for (std::size_t k = 0; k < m;) {
    if (src[k] >= 0) {
      ++k;
      continue;
    }
    std::size_t e = k;
    while (e < m && src[e] < 0) ++e;
    const double gap_s = static_cast<double>(e - k + 1) * h;
    if (gap_s > opt.max_gap_s + 0.5 * h) {
      std::ostringstream s;
      s << "REFLEX_JOINTS has a gap of " << gap_s * 1e3 << " ms after utime "
        << joints[src[k - 1]].utime << " (longest bridged: " << opt.max_gap_s * 1e3
        << " ms); record a log without long dropouts";
      throw CalibError(s.str());
    }
    n_missing += e - k;
    const long lo = std::max(0L, static_cast<long>(k) - guard);
    const long hi = std::min(static_cast<long>(m) - 1, static_cast<long>(e) + guard);
    for (long j = lo; j <= hi; ++j) valid[j] = 0;
    k = e;
  }

  PlatformTrajectory tr;
  tr.t0_us = t0;
  tr.h_s = h;
  tr.valid = valid;
  tr.source = src;
  tr.n_missing = n_missing;
  // Joint samples on the grid; missing ones linear between their measured neighbours.
  std::vector<JointSample> g(m);
  for (std::size_t k = 0; k < m; ++k) {
    if (src[k] >= 0) {
      g[k] = joints[src[k]];
      continue;
    }
    std::size_t a = k, b = k;
    while (src[a] < 0) --a;
    while (src[b] < 0) ++b;
    const double w = static_cast<double>(k - a) / static_cast<double>(b - a);
    g[k] = joints[src[a]];
    g[k].q_a_rad = (1 - w) * joints[src[a]].q_a_rad + w * joints[src[b]].q_a_rad;
    g[k].tau_m_Nm = (1 - w) * joints[src[a]].tau_m_Nm + w * joints[src[b]].tau_m_Nm;
    g[k].utime = t0 + static_cast<std::int64_t>(std::llround(static_cast<double>(k) * h * 1e6));
  }
  const std::vector<JointSample>& grid = g;
  const std::size_t ng = m;
  const auto sos = butterworth_lowpass(opt.order, opt.cutoff_hz, 1.0 / h);
  tr.q_a.assign(ng, core::Vec3::Zero());
  tr.qd_a = tr.qdd_a = tr.tau_m_Nm = tr.q_a;
  std::vector<double> sig(ng);
  for (int j = 0; j < 3; ++j) {
    for (std::size_t i = 0; i < ng; ++i) sig[i] = grid[i].q_a_rad[j];
    const auto qf = filtfilt(sos, sig);
    const auto qd = derivative(qf, h);
    const auto qdd = second_derivative(qf, h);
    for (std::size_t i = 0; i < ng; ++i) sig[i] = grid[i].tau_m_Nm[j];
    const auto tf = opt.filter_torque ? filtfilt(sos, sig) : sig;
    for (std::size_t i = 0; i < ng; ++i) {
      tr.q_a[i][j] = qf[i];
      tr.qd_a[i][j] = qd[i];
      tr.qdd_a[i][j] = qdd[i];
      tr.tau_m_Nm[i][j] = tf[i];
    }
  }

  tr.x.assign(ng, core::Vec3::Zero());
  tr.xd = tr.xdd = tr.x;
  core::Workspace ws;
  core::Vec3 x = model.config().home_x;
  bool have_prev = false;
  for (std::size_t i = 0; i < ng; ++i) {
    if (!robust_forward_kinematics(model, tr.q_a[i], have_prev, x)) {
      std::ostringstream s;
      s << "forward kinematics failed at joint sample " << i << " (utime " << grid[i].utime
        << ", q_a = [" << tr.q_a[i].transpose()
        << "] rad): no seed (previous pose, home, task-space grid) converged to the robot's "
           "assembly mode; wrong robot file or encoder offsets?";
      throw CalibError(s.str());
    }
    have_prev = true;
    // Velocity: J_qa_x xd = qd_a (solve, never invert); kinematics() needs xd for Jd, so two steps.
    if (!model.kinematics(x, core::Vec3::Zero(), ws))
      throw CalibError("kinematics failed (pose unreachable) at joint sample " + std::to_string(i));
    const core::Vec3 xd = ws.lu_J_qa_x.solve(tr.qd_a[i]);
    model.kinematics(x, xd, ws);
    // qdd_a = J_qa_x xdd + Jd_qa_x xd
    tr.x[i] = x;
    tr.xd[i] = xd;
    tr.xdd[i] = ws.lu_J_qa_x.solve(tr.qdd_a[i] - ws.Jd_qa_x * xd);
  }
  return tr;
}

PlatformTrajectory truth_trajectory(const core::Model& model, const std::vector<TruthSample>& truth) {
  if (truth.size() < 10)
    throw CalibError(std::string("too few ") + kTruthChannel + " samples (" +
                     std::to_string(truth.size()) + "): ground truth exists in sim logs only");
  // Grid from the median period. Nothing is filtered, so a sample the logger dropped is only not
  // fitted, and neither is the one after it (the torque hold may reach back one sample).
  std::vector<std::int64_t> dts(truth.size() - 1);
  for (std::size_t i = 0; i + 1 < truth.size(); ++i) dts[i] = truth[i + 1].utime - truth[i].utime;
  std::nth_element(dts.begin(), dts.begin() + dts.size() / 2, dts.end());
  const std::int64_t h_us = dts[dts.size() / 2];
  if (h_us <= 0) throw CalibError(std::string(kTruthChannel) + " utimes do not increase");
  const std::int64_t t0 = truth.front().utime;
  const std::size_t n = static_cast<std::size_t>((truth.back().utime - t0) / h_us) + 1;
  PlatformTrajectory tr;
  tr.t0_us = t0;
  tr.h_s = 1e-6 * static_cast<double>(h_us);
  tr.valid.assign(n, 0);
  tr.source.assign(n, -1);
  tr.q_a.assign(n, core::Vec3::Zero());
  tr.qd_a = tr.qdd_a = tr.tau_m_Nm = tr.x = tr.xd = tr.xdd = tr.q_a;
  core::Workspace ws;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const TruthSample& s = truth[i];
    if ((s.utime - t0) % h_us != 0) {
      std::ostringstream m;
      m << kTruthChannel << " sample " << i << " (utime " << s.utime << ") is off the "
        << h_us << " us grid";
      throw CalibError(m.str());
    }
    const std::size_t k = static_cast<std::size_t>((s.utime - t0) / h_us);
    if (!model.kinematics(s.x, s.xd, ws))
      throw CalibError("kinematics failed at truth sample " + std::to_string(i));
    tr.source[k] = static_cast<int>(i);
    tr.x[k] = s.x;
    tr.xd[k] = s.xd;
    tr.xdd[k] = s.xdd;
    tr.tau_m_Nm[k] = s.tau_m_Nm;
    for (int c = 0; c < core::kNumChains; ++c) {
      tr.q_a[k][c] = ws.q[3 * c];
      tr.qd_a[k][c] = ws.qd[3 * c];
    }
    tr.qdd_a[k] = ws.J_qa_x * s.xdd + ws.Jd_qa_x * s.xd;
  }
  for (std::size_t k = 0; k < n; ++k) {
    if (tr.source[k] >= 0) {
      tr.valid[k] = k == 0 || tr.source[k - 1] >= 0;
      continue;
    }
    ++tr.n_missing;  // a reachable state for the model calls: the previous sample's
    tr.x[k] = tr.x[k - 1], tr.xd[k] = tr.xd[k - 1], tr.xdd[k] = tr.xdd[k - 1];
    tr.tau_m_Nm[k] = tr.tau_m_Nm[k - 1];
    tr.q_a[k] = tr.q_a[k - 1], tr.qd_a[k] = tr.qd_a[k - 1], tr.qdd_a[k] = tr.qdd_a[k - 1];
  }
  return tr;
}

}  // namespace reflex::calib
