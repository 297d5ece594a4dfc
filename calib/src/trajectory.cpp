#include "reflex/calib/trajectory.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "reflex/calib/signal.h"

namespace reflex::calib {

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
  for (std::size_t i = 0; i < dts.size(); ++i)
    if (std::abs(dts[i] - h) > opt.max_jitter * h) {
      std::ostringstream s;
      s << "REFLEX_JOINTS is not uniformly sampled: gap of " << dts[i] * 1e3 << " ms after sample "
        << i << " (utime " << joints[i].utime << "), period " << h * 1e3
        << " ms; calibrate a log without dropped samples";
      throw CalibError(s.str());
    }

  PlatformTrajectory tr;
  tr.t0_us = joints.front().utime;
  tr.h_s = h;
  const auto sos = butterworth_lowpass(opt.order, opt.cutoff_hz, 1.0 / h);
  tr.q_a.assign(n, core::Vec3::Zero());
  tr.qd_a = tr.qdd_a = tr.tau_m_Nm = tr.q_a;
  std::vector<double> sig(n);
  for (int j = 0; j < 3; ++j) {
    for (std::size_t i = 0; i < n; ++i) sig[i] = joints[i].q_a_rad[j];
    const auto qf = filtfilt(sos, sig);
    const auto qd = derivative(qf, h);
    const auto qdd = second_derivative(qf, h);
    for (std::size_t i = 0; i < n; ++i) sig[i] = joints[i].tau_m_Nm[j];
    const auto tf = opt.filter_torque ? filtfilt(sos, sig) : sig;
    for (std::size_t i = 0; i < n; ++i) {
      tr.q_a[i][j] = qf[i];
      tr.qd_a[i][j] = qd[i];
      tr.qdd_a[i][j] = qdd[i];
      tr.tau_m_Nm[i][j] = tf[i];
    }
  }

  tr.x.assign(n, core::Vec3::Zero());
  tr.xd = tr.xdd = tr.x;
  core::Workspace ws;
  core::Vec3 x = model.config().home_x;
  for (std::size_t i = 0; i < n; ++i) {
    const core::FkStatus st = model.forward_kinematics(tr.q_a[i], x);
    if (st != core::FkStatus::kConverged) {
      // A far seed (first sample) may need the home pose; retry once from it.
      x = model.config().home_x;
      if (model.forward_kinematics(tr.q_a[i], x) != core::FkStatus::kConverged) {
        std::ostringstream s;
        s << "forward kinematics failed at joint sample " << i << " (utime " << joints[i].utime
          << ", q_a = [" << tr.q_a[i].transpose() << "] rad)";
        throw CalibError(s.str());
      }
    }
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

}  // namespace reflex::calib
