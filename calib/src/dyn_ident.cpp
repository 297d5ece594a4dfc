#include "reflex/calib/dyn_ident.h"
#include "reflex/calib/progress.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <vector>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include <ceres/ceres.h>
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace reflex::calib {

namespace {

using core::Mat3P;
using core::Vec3;
using core::VecP;
using Clock = std::chrono::steady_clock;
constexpr int kP = core::kNumParams;

// r = Y theta - y for one sample: linear, so the Jacobian is Y itself.
class TorqueResidual : public ceres::SizedCostFunction<3, kP> {
 public:
  TorqueResidual(const Mat3P& Y, const Vec3& y) : Y_(Y), y_(y) {}
  bool Evaluate(double const* const* p, double* r, double** J) const override {
    const Eigen::Map<const VecP> th(p[0]);
    Eigen::Map<Vec3> res(r);
    res = Y_ * th - y_;
    if (J && J[0]) {
      Eigen::Map<Eigen::Matrix<double, 3, kP, Eigen::RowMajor>> jac(J[0]);
      jac = Y_;
    }
    return true;
  }

 private:
  Mat3P Y_;
  Vec3 y_;
};

// min |Y th - y|^2 s.t. th >= 0 from the normal equations G = Y^T Y, b = Y^T y: Lawson-Hanson
// active set (exact in finitely many steps), on the column-scaled system for conditioning.
VecP nnls_normal(const Eigen::Matrix<double, kP, kP>& G0, const VecP& b0) {
  VecP d;
  for (int j = 0; j < kP; ++j) d[j] = G0(j, j) > 0 ? 1.0 / std::sqrt(G0(j, j)) : 1.0;
  const Eigen::Matrix<double, kP, kP> G = d.asDiagonal() * G0 * d.asDiagonal();
  const VecP b = d.cwiseProduct(b0);
  VecP x = VecP::Zero();
  std::array<bool, kP> P{};  // passive (free) set
  auto solve_passive = [&](VecP& z) {
    std::vector<int> idx;
    for (int j = 0; j < kP; ++j)
      if (P[j]) idx.push_back(j);
    z.setZero();
    if (idx.empty()) return;
    const int m = static_cast<int>(idx.size());
    Eigen::MatrixXd Gp(m, m);
    Eigen::VectorXd bp(m);
    for (int r = 0; r < m; ++r) {
      bp[r] = b[idx[r]];
      for (int c = 0; c < m; ++c) Gp(r, c) = G(idx[r], idx[c]);
    }
    const Eigen::VectorXd zp = Gp.ldlt().solve(bp);
    for (int r = 0; r < m; ++r) z[idx[r]] = zp[r];
  };
  for (int outer = 0; outer < 3 * kP; ++outer) {
    const VecP w = b - G * x;  // negative gradient
    int jmax = -1;
    double wmax = 1e-12 * std::max(1.0, b.cwiseAbs().maxCoeff());
    for (int j = 0; j < kP; ++j)
      if (!P[j] && w[j] > wmax) {
        wmax = w[j];
        jmax = j;
      }
    if (jmax < 0) break;  // KKT satisfied
    P[jmax] = true;
    for (int inner = 0; inner < 3 * kP; ++inner) {
      VecP z;
      solve_passive(z);
      bool feasible = true;
      for (int j = 0; j < kP; ++j)
        if (P[j] && z[j] <= 0.0) feasible = false;
      if (feasible) {
        x = z;
        break;
      }
      double alpha = 1.0;
      for (int j = 0; j < kP; ++j)
        if (P[j] && z[j] <= 0.0) alpha = std::min(alpha, x[j] / (x[j] - z[j]));
      x += alpha * (z - x);
      for (int j = 0; j < kP; ++j)
        if (P[j] && x[j] <= 1e-15) {
          P[j] = false;
          x[j] = 0.0;
        }
    }
  }
  return d.cwiseProduct(x);
}

const char* kNames[kP] = {"th1",
                          "th2",
                          "th3",
                          "th4",
                          "th5",
                          "chain1.viscous_active",
                          "chain1.viscous_passive",
                          "chain1.coulomb_active",
                          "chain1.coulomb_passive",
                          "chain2.viscous_active",
                          "chain2.viscous_passive",
                          "chain2.coulomb_active",
                          "chain2.coulomb_passive",
                          "chain3.viscous_active",
                          "chain3.viscous_passive",
                          "chain3.coulomb_active",
                          "chain3.coulomb_passive"};

}  // namespace

const char* param_name(int i) { return i >= 0 && i < kP ? kNames[i] : "?"; }

DynIdentResult identify_dynamics(const core::Model& model, const LogData& log,
                                 const DynIdentOptions& opt, std::ostream* progress) {
  const auto t_start = Clock::now();
  if (opt.from_truth && log.truth.empty())
    throw CalibError("log '" + log.path + "' has no " + kTruthChannel +
                     " messages: identification from ground truth needs a sim log");
  if (!opt.from_truth && log.joints.empty())
    throw CalibError("log '" + log.path + "' has no " + kJointsChannel +
                     " messages (joints_t with q_a, qd_a, tau_m): nothing to identify from");
  const PlatformTrajectory tr = opt.from_truth
                                    ? truth_trajectory(model, log.truth)
                                    : platform_trajectory(model, log.joints, opt.trajectory);
  const bool parallel_filter = opt.parallel_filter && !opt.from_truth;
  const std::size_t n = tr.size();
  const std::size_t trim = static_cast<std::size_t>(std::lround(opt.trim_s / tr.h_s));
  if (n <= 2 * trim + 2)
    throw CalibError("log too short: " + std::to_string(n) + " joint samples");
  // Measured samples away from the ends and from gaps. With the parallel filter the fitted
  // signals are band-limited to the cutoff: decimate to its Nyquist rate (Gautier), so that the
  // residuals stay roughly uncorrelated and sigma^2 (Y^T Y)^-1 does not understate the std devs.
  const std::size_t decim =
      parallel_filter
          ? std::max<std::size_t>(1, static_cast<std::size_t>(0.5 / (opt.trajectory.cutoff_hz * tr.h_s)))
          : 1;
  std::vector<std::size_t> idx;
  for (std::size_t i = trim; i + trim < n; ++i)
    if (tr.valid[i] && (i - trim) % decim == 0) idx.push_back(i);
  const std::size_t usable = idx.size();
  const std::size_t n_val = static_cast<std::size_t>(opt.holdout_fraction * usable);
  const std::size_t n_train = usable - n_val;
  if (static_cast<double>(n_train * decim) * tr.h_s < opt.min_duration_s) {
    std::ostringstream s;
    s << "log too short: " << n * tr.h_s << " s of " << kJointsChannel << " leave "
      << n_train * decim * tr.h_s << " s for identification after trimming " << opt.trim_s
      << " s per end and holding out " << opt.holdout_fraction * 100
      << " % for validation; at least " << opt.min_duration_s << " s are needed";
    throw CalibError(s.str());
  }

  // Regressor rows and targets y = tau_m - J_x_qa^T g_x on the whole grid (the parallel filter
  // needs contiguous signals), then the usable samples.
  std::vector<Mat3P> Yg(n, Mat3P::Zero());
  std::vector<Vec3> yg(n, Vec3::Zero());
  {
    core::Workspace ws;
    const double s = std::clamp(opt.torque_hold_shift, 0.0, 1.0);
    for (std::size_t i = 0; i < n; ++i) {
      if (!model.kinematics(tr.x[i], tr.xd[i], ws)) {
        if (tr.valid[i] && i >= trim && i + trim < n)
          throw CalibError("kinematics failed at joint sample " + std::to_string(i));
        continue;  // a bridged or trimmed sample: not fitted
      }
      model.dynamics(ws);
      model.regressor_tau(ws, tr.xdd[i], Yg[i]);
      const Vec3 tau = i > 0 ? ((1.0 - s) * tr.tau_m_Nm[i] + s * tr.tau_m_Nm[i - 1]).eval()
                             : tr.tau_m_Nm[i];
      yg[i] = tau - model.motor_torque(ws, ws.g_x);
    }
    if (parallel_filter) {
      const auto sos =
          butterworth_lowpass(opt.trajectory.order, opt.trajectory.cutoff_hz, 1.0 / tr.h_s);
      std::vector<double> sig(n);
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < kP; ++c) {
          for (std::size_t i = 0; i < n; ++i) sig[i] = Yg[i](r, c);
          sig = filtfilt(sos, sig);
          for (std::size_t i = 0; i < n; ++i) Yg[i](r, c) = sig[i];
        }
        for (std::size_t i = 0; i < n; ++i) sig[i] = yg[i][r];
        sig = filtfilt(sos, sig);
        for (std::size_t i = 0; i < n; ++i) yg[i][r] = sig[i];
      }
    }
  }
  std::vector<Mat3P> Y(usable);
  std::vector<Vec3> y(usable), tau_raw(usable);
  for (std::size_t k = 0; k < usable; ++k) {
    Y[k] = Yg[idx[k]];
    y[k] = yg[idx[k]];
    tau_raw[k] = y[k];
  }

  // Parameters held at the robot file's value (theta4, see dyn_ident.h).
  std::array<bool, kP> fixed{};
  fixed[3] = opt.fix_platform_mass;
  const VecP th_file = model.dynamics_params().theta();

  // Conditioning of the identification part (normal matrix, columns normalised).
  Eigen::Matrix<double, kP, kP> G_all = Eigen::Matrix<double, kP, kP>::Zero();
  for (std::size_t k = 0; k < n_train; ++k) G_all.noalias() += Y[k].transpose() * Y[k];
  // The free parameters' normal matrix: a fixed one's row and column become the identity (its
  // offset from the fixed value is then 0 and it does not change the scaled spectrum's range).
  Eigen::Matrix<double, kP, kP> G = G_all;
  for (int j = 0; j < kP; ++j)
    if (fixed[j]) {
      G.row(j).setZero();
      G.col(j).setZero();
      G(j, j) = 1.0;
    }
  DynIdentResult out;
  out.fixed = fixed;
  {
    VecP da;
    for (int j = 0; j < kP; ++j) da[j] = G_all(j, j) > 0 ? 1.0 / std::sqrt(G_all(j, j)) : 0.0;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, kP, kP>> esa(
        da.asDiagonal() * G_all * da.asDiagonal(), Eigen::EigenvaluesOnly);
    out.condition_all_scaled = esa.eigenvalues()[0] > 0
                                   ? std::sqrt(esa.eigenvalues()[kP - 1] / esa.eigenvalues()[0])
                                   : std::numeric_limits<double>::infinity();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, kP, kP>> es(G);
    const auto ev = es.eigenvalues();
    out.condition_raw = ev[0] > 0 ? std::sqrt(ev[kP - 1] / ev[0])
                                  : std::numeric_limits<double>::infinity();
    VecP d;
    for (int j = 0; j < kP; ++j) d[j] = G(j, j) > 0 ? 1.0 / std::sqrt(G(j, j)) : 0.0;
    const Eigen::Matrix<double, kP, kP> Gs = d.asDiagonal() * G * d.asDiagonal();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, kP, kP>> ess(Gs);
    const auto evs = ess.eigenvalues();
    out.condition_scaled = evs[0] > 0 ? std::sqrt(evs[kP - 1] / evs[0])
                                      : std::numeric_limits<double>::infinity();
    std::string zero_cols;
    for (int j = 0; j < kP; ++j)
      if (G(j, j) <= 1e-12 * G.diagonal().maxCoeff()) zero_cols += std::string(" ") + kNames[j];
    if (!zero_cols.empty() || !(out.condition_scaled <= opt.max_condition)) {
      // Name the parameters that make up the weakest direction.
      const auto v = ess.eigenvectors().col(0);
      std::ostringstream s;
      s << "motion not exciting enough: regressor "
        << (zero_cols.empty() ? "ill-conditioned" : "rank-deficient") << " (condition number "
        << out.condition_scaled << " after column scaling, limit " << opt.max_condition << ")";
      if (!zero_cols.empty()) s << "; parameters without any excitation:" << zero_cols;
      s << "; weakest direction mostly";
      for (int j = 0; j < kP; ++j)
        if (std::abs(v[j]) > 0.3) s << " " << kNames[j] << " (" << std::setprecision(2) << v[j]
                                    << ")";
      s << "; use an excitation trajectory that moves all joints in both directions";
      throw CalibError(s.str());
    }
  }

  // Start: the exact bounded solution of the linear LS (Lawson-Hanson NNLS on the normal
  // equations); then Ceres on the same bounded problem. Clipping the unconstrained solution
  // instead left Ceres' trust region crawling along the ill-conditioned inertial directions
  // (seen on sim logs: 50 iterations, torque residual 10x the true parameters').
  VecP b = VecP::Zero();
  for (std::size_t k = 0; k < n_train; ++k) b.noalias() += Y[k].transpose() * y[k];
  // Lower bounds: friction >= 0; masses and inertias >= min_inertial (> 0: the robot file
  // and so the services refuse theta <= 0); a fixed parameter's "bound" is its value.
  // th = lb + z with z >= 0 (z = 0 for the fixed ones).
  VecP lb = VecP::Zero();
  lb.head<core::kNumInertial>().setConstant(opt.min_inertial);
  std::vector<int> fixed_idx;
  for (int j = 0; j < kP; ++j)
    if (fixed[j]) {
      lb[j] = th_file[j];
      fixed_idx.push_back(j);
    }
  VecP rhs = b - G_all * lb;
  for (int j : fixed_idx) rhs[j] = 0.0;
  VecP th = lb + nnls_normal(G, rhs);
  ceres::Problem problem;
  for (std::size_t k = 0; k < n_train; ++k)
    problem.AddResidualBlock(new TorqueResidual(Y[k], y[k]), nullptr, th.data());
  for (int j = 0; j < kP; ++j)
    if (!fixed[j]) problem.SetParameterLowerBound(th.data(), j, lb[j]);
  if (!fixed_idx.empty())
    problem.SetManifold(th.data(), new ceres::SubsetManifold(kP, fixed_idx));
  SolveStats st;
  const ceres::Solver::Summary summary = solve_least_squares(problem, opt.max_iterations, progress,
                                                             /*show_step=*/false, "dynamics identification", st);
  out.solve_time_s = st.solve_time_s;
  out.iterations = st.iterations;
  out.theta = th;

  // Covariance sigma^2 (Y^T Y)^-1 with the residual variance; G is well conditioned here.
  const double s2 = 2.0 * summary.final_cost / std::max(1.0, 3.0 * n_train - kP);
  const Eigen::Matrix<double, kP, kP> C = G.ldlt().solve(Eigen::Matrix<double, kP, kP>::Identity());
  for (int j = 0; j < kP; ++j) {
    out.std_theta[j] = std::sqrt(std::max(0.0, C(j, j) * s2));
    out.rel_std_theta[j] = th[j] != 0.0 ? out.std_theta[j] / std::abs(th[j])
                                        : std::numeric_limits<double>::infinity();
    out.at_bound[j] = !fixed[j] && th[j] <= lb[j] * (1.0 + 1e-9) + 1e-15;
    if (fixed[j]) out.std_theta[j] = out.rel_std_theta[j] = 0.0;
  }
  out.dynamics = model.dynamics_params();
  out.dynamics.set_theta(th);
  {
    // The services load only parameters giving a positive definite M_x (robot_yaml): check at
    // home so that no unloadable robot file is written.
    core::Model m2 = model;
    m2.set_dynamics(out.dynamics);
    core::Workspace w2;
    if (!m2.kinematics(m2.config().home_x, core::Vec3::Zero(), w2))
      throw CalibError("home pose unreachable in the robot file");
    m2.dynamics(w2);
    if (Eigen::LLT<core::Mat3>(w2.M_x).info() != Eigen::Success)
      throw CalibError(
          "identified inertial parameters give a non-positive-definite M_x at home: the "
          "excitation does not determine theta (see the relative std devs); excite harder");
  }

  // Torque fit: identification part and held-out part, against the measured torques.
  auto fq = [&](std::size_t k0, std::size_t k1, std::array<FitQuality, 3>& q) {
    for (int j = 0; j < 3; ++j) {
      std::vector<double> meas, mod;
      for (std::size_t k = k0; k < k1; ++k) {
        meas.push_back(tau_raw[k][j]);
        mod.push_back((Y[k] * th)[j]);
      }
      q[j] = fit_quality(meas, mod);
    }
  };
  fq(0, n_train, out.train);
  fq(n_train, usable, out.validation);
  out.validation_nrmse_mean =
      (out.validation[0].nrmse + out.validation[1].nrmse + out.validation[2].nrmse) / 3.0;
  out.n_train = n_train;
  out.n_validation = n_val;
  out.torque_hold_shift = std::clamp(opt.torque_hold_shift, 0.0, 1.0);
  out.total_time_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  return out;
}

DynIdentResult identify_dynamics_estimating_hold(const core::Model& model, const LogData& log,
                                                 DynIdentOptions opt, std::ostream* progress) {
  const auto t_start = Clock::now();
  int evals = 0;
  auto run = [&](double s) {
    opt.torque_hold_shift = s;
    ++evals;
    return identify_dynamics(model, log, opt, nullptr);
  };
  auto cost = [](const DynIdentResult& r) {
    double c = 0.0;
    for (const FitQuality& q : r.train) c += q.rmse * q.rmse;
    return c;
  };
  DynIdentResult best;
  double best_s = 0.0, best_c = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= 10; ++i) {
    DynIdentResult r = run(0.1 * i);
    const double c = cost(r);
    if (progress)
      *progress << "  torque hold " << std::fixed << std::setprecision(2) << 0.1 * i
                << " samples: torque rms " << std::scientific << std::setprecision(4)
                << std::sqrt(c / 3.0) << " Nm\n" << std::defaultfloat << std::flush;
    if (c < best_c) best = std::move(r), best_s = 0.1 * i, best_c = c;
  }
  // Golden section on [best - 0.1, best + 0.1] (clipped to [0, 1]).
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double a = std::max(0.0, best_s - 0.1), b = std::min(1.0, best_s + 0.1);
  double x1 = b - g * (b - a), x2 = a + g * (b - a);
  DynIdentResult r1 = run(x1), r2 = run(x2);
  double c1 = cost(r1), c2 = cost(r2);
  while (b - a > 0.005) {
    if (c1 <= c2) {
      b = x2, x2 = x1, c2 = c1, r2 = std::move(r1);
      x1 = b - g * (b - a);
      r1 = run(x1), c1 = cost(r1);
    } else {
      a = x1, x1 = x2, c1 = c2, r1 = std::move(r2);
      x2 = a + g * (b - a);
      r2 = run(x2), c2 = cost(r2);
    }
  }
  if (c1 < best_c) best = std::move(r1), best_c = c1;
  if (c2 < best_c) best = std::move(r2), best_c = c2;
  best.torque_hold_estimated = true;
  best.hold_evaluations = evals;
  best.total_time_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  if (progress)
    *progress << "  torque hold estimated: " << std::setprecision(3) << best.torque_hold_shift
              << " samples (" << evals << " identifications)\n" << std::flush;
  return best;
}

void print_report(const DynIdentResult& r, std::ostream& os) {
  os << "Dynamics identification from " << r.n_train << " samples, validated on " << r.n_validation
     << " held-out samples\n";
  os << "  regressor condition number " << std::scientific << std::setprecision(3)
     << r.condition_raw << " (raw), " << r.condition_scaled << " (columns normalised)";
  if (r.fixed[3])
    os << "; with th4 free " << r.condition_all_scaled
       << " (th4 is held at the robot file's value: platform mass and mass at the link-2 tips "
          "are not separable)";
  os << "\n" << std::defaultfloat;
  os << "  parameter                        value        std      rel std\n";
  for (int j = 0; j < kP; ++j) {
    os << "  " << std::left << std::setw(26) << kNames[j] << std::right << std::setw(13)
       << std::setprecision(6) << r.theta[j] << std::setw(11) << std::setprecision(2)
       << std::scientific << r.std_theta[j] << std::fixed << std::setw(10);
    if (std::isfinite(r.rel_std_theta[j]) && !r.at_bound[j] && !r.fixed[j])
      os << std::setprecision(2) << r.rel_std_theta[j] * 100 << " %";
    else
      os << "-";
    if (r.at_bound[j]) os << "  (at bound)";
    if (r.fixed[j]) os << "  (fixed: robot file)";
    os << std::defaultfloat << "\n";
  }
  {
    // Torques can fit well while single parameters are not determined (near-collinear columns):
    // say which ones, so nobody reads physics into them.
    std::string weak;
    for (int j = 0; j < kP; ++j)
      if (!r.at_bound[j] && !r.fixed[j] && r.rel_std_theta[j] > 0.1) weak += std::string(" ") + kNames[j];
    if (!weak.empty())
      os << "  WARNING: relative std > 10 % (not determined by this excitation):" << weak << "\n";
  }
  os << "  torque fit per joint   NRMSE identification  validation   RMSE validation [Nm]\n";
  for (int j = 0; j < 3; ++j)
    os << "    joint " << j + 1 << std::fixed << std::setprecision(4) << std::setw(22)
       << r.train[j].nrmse << std::setw(13) << r.validation[j].nrmse << std::setw(17)
       << r.validation[j].rmse << "\n";
  os << "  validation NRMSE (mean) " << r.validation_nrmse_mean << "\n";
  os << "  torque hold " << std::setprecision(3) << r.torque_hold_shift << " samples"
     << (r.torque_hold_estimated
             ? " (estimated from the log: best torque fit over " + std::to_string(r.hold_evaluations) +
                   " identifications)"
             : " (given)")
     << "\n";
  os << "  solver: " << r.iterations << " iterations, " << std::setprecision(3) << r.solve_time_s
     << " s; total " << r.total_time_s << " s\n"
     << std::defaultfloat;
}

}  // namespace reflex::calib
