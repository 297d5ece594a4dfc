#include "reflex/calib/imu_calib.h"
#include "reflex/calib/progress.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <memory>
#include <sstream>

#include <ceres/ceres.h>
#include <ceres/cubic_interpolation.h>
#include <Eigen/SVD>

#include "reflex/core/imu_model.h"

namespace reflex::calib {

namespace {

using core::Mat3;
using core::Vec3;
using Clock = std::chrono::steady_clock;
// Platform state x, xd, xdd (9 values per joint sample), cubic (Catmull-Rom) in the sample index,
// so that the IMU time offset can be a continuous parameter.
using Grid = ceres::Grid1D<double, 9>;
using Interp = ceres::CubicInterpolator<Grid>;

constexpr double kRadToDeg = 180.0 / M_PI;

// One IMU sample's eq. (10) terms: gyro and accel residuals, each normalised by the measured
// maxima. Parameters: (E)p_S [m], Euler xyz [rad], gyro bias [rad/s], accel bias [m/s^2], dt [s].
struct ImuResidual {
  const Interp* interp;
  double s;       // grid index of the IMU sample's time
  double inv_h;   // [1/s]
  double inv_w;   // 1 / omega_max
  double inv_a;   // 1 / a_max
  Vec3 w_meas, f_meas, g0;

  template <class T>
  bool operator()(const T* p, const T* e, const T* bg, const T* ba, const T* dt, T* r) const {
    T v[9];
    interp->Evaluate(T(s) - dt[0] * inv_h, v);  // model at t - dt: the IMU lags by dt
    const Eigen::Matrix<T, 3, 1> x(v[0], v[1], v[2]), xd(v[3], v[4], v[5]), xdd(v[6], v[7], v[8]);
    Eigen::Matrix<T, 3, 1> w, f;
    core::imu_output<T>(x, xd, xdd, p, e, g0, w, f);  // eqs. (8), (9)
    for (int k = 0; k < 3; ++k) {
      r[k] = (T(w_meas[k]) - w[k] - bg[k]) * inv_w;
      r[3 + k] = (T(f_meas[k]) - f[k] - ba[k]) * inv_a;
    }
    return true;
  }
};

struct Params {
  double p[3]{0, 0, 0};
  double e[3]{0, 0, 0};  // [rad]
  double bg[3]{0, 0, 0};
  double ba[3]{0, 0, 0};
  double dt[1]{0};
};

// Modelled signals for all samples at the given parameters: rows gyro xyz, accel xyz.
std::array<std::vector<double>, 6> modelled(const std::vector<ImuResidual>& res, const Params& q) {
  std::array<std::vector<double>, 6> out;
  for (auto& v : out) v.resize(res.size());
  double r[6];
  for (std::size_t i = 0; i < res.size(); ++i) {
    res[i](q.p, q.e, q.bg, q.ba, q.dt, r);
    for (int k = 0; k < 3; ++k) {
      out[k][i] = res[i].w_meas[k] - r[k] / res[i].inv_w;
      out[3 + k][i] = res[i].f_meas[k] - r[3 + k] / res[i].inv_a;
    }
  }
  return out;
}

ChannelQuality quality(const std::vector<ImuResidual>& res, const Params& q) {
  const auto mod = modelled(res, q);
  ChannelQuality cq;
  std::vector<double> meas(res.size());
  for (int c = 0; c < 6; ++c) {
    for (std::size_t i = 0; i < res.size(); ++i)
      meas[i] = c < 3 ? res[i].w_meas[c] : res[i].f_meas[c - 3];
    cq[c] = fit_quality(meas, mod[c]);
  }
  return cq;
}

double half_cost(const std::vector<ImuResidual>& res, const Params& q) {
  double c = 0.0, r[6];
  for (const auto& f : res) {
    f(q.p, q.e, q.bg, q.ba, q.dt, r);
    for (double v : r) c += 0.5 * v * v;
  }
  return c;
}

// Closed-form initial guess (beyond the paper's particle swarm): alternate
//  (a) rotation S_R_E by Wahba's problem (SVD) aligning modelled E-frame gyro and accel vectors
//      with the measured S-frame ones, and
//  (b) the in-plane lever arm (and accel bias) by linear least squares given the rotation, since
//      (8) is linear in p: a_E = u + [-wd py - w^2 px, wd px - w^2 py, 0].
void closed_form_guess(const std::vector<ImuResidual>& res, const ImuCalibOptions& opt,
                       Params& q) {
  const std::size_t n = res.size();
  // E-frame quantities at zero lever arm in x-y (z is held), zero rotation.
  std::vector<Vec3> u(n);
  std::vector<double> w(n), wd(n);
  {
    double v[9];
    const double zero[3] = {0, 0, 0};
    for (std::size_t i = 0; i < n; ++i) {
      res[i].interp->Evaluate(res[i].s, v);
      const Vec3 x(v[0], v[1], v[2]), xd(v[3], v[4], v[5]), xdd(v[6], v[7], v[8]);
      const double p0[3] = {0.0, 0.0, q.p[2]};
      Vec3 om, f;
      core::imu_output<double>(x, xd, xdd, p0, zero, res[i].g0, om, f);
      u[i] = f;
      w[i] = xd[2];
      wd[i] = xdd[2];
    }
  }
  const double wa = res.front().inv_a * res.front().inv_a;
  const double ww = res.front().inv_w * res.front().inv_w;
  Vec3 mean_f = Vec3::Zero(), mean_om = Vec3::Zero();
  for (const auto& r : res) {
    mean_f += r.f_meas / static_cast<double>(n);
    mean_om += r.w_meas / static_cast<double>(n);
  }
  double mean_w = 0.0;
  for (double v : w) mean_w += v / static_cast<double>(n);

  Mat3 R_S_E = Mat3::Identity();
  for (int it = 0; it < opt.init_alternations; ++it) {
    // (a) Wahba: maximise sum_i w_i f_S_i^T R a_E_i; with biases, on mean-removed vectors.
    std::vector<Vec3> aE(n);
    Vec3 mean_aE = Vec3::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      aE[i] = u[i] + Vec3(-wd[i] * q.p[1] - w[i] * w[i] * q.p[0],
                          wd[i] * q.p[0] - w[i] * w[i] * q.p[1], 0.0);
      mean_aE += aE[i] / static_cast<double>(n);
    }
    Mat3 B = Mat3::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      if (opt.estimate_bias) {
        B += wa * (res[i].f_meas - mean_f) * (aE[i] - mean_aE).transpose();
        B += ww * (res[i].w_meas - mean_om) * Vec3(0, 0, w[i] - mean_w).transpose();
      } else {
        B += wa * res[i].f_meas * aE[i].transpose();
        B += ww * res[i].w_meas * Vec3(0, 0, w[i]).transpose();
      }
    }
    Eigen::JacobiSVD<Mat3> svd(B, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Mat3 D = Mat3::Identity();
    D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
    R_S_E = svd.matrixU() * D * svd.matrixV().transpose();
    if (opt.estimate_bias) {
      const Vec3 bg = mean_om - R_S_E * Vec3(0, 0, mean_w);
      for (int k = 0; k < 3; ++k) q.bg[k] = bg[k];
    }
    // (b) linear LS for [px, py] (+ accel bias c_E = E_R_S b_a) given the rotation.
    const int m = opt.estimate_bias ? 5 : 2;
    Eigen::Matrix<double, 5, 5> N = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> b = Eigen::Matrix<double, 5, 1>::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      Eigen::Matrix<double, 3, 5> A = Eigen::Matrix<double, 3, 5>::Zero();
      A << -w[i] * w[i], -wd[i], 1, 0, 0,  //
          wd[i], -w[i] * w[i], 0, 1, 0,    //
          0, 0, 0, 0, 1;
      const Vec3 r = R_S_E.transpose() * res[i].f_meas - u[i];
      N += A.transpose() * A;
      b += A.transpose() * r;
    }
    const Eigen::VectorXd sol = N.topLeftCorner(m, m).ldlt().solve(b.head(m));
    q.p[0] = sol[0];
    q.p[1] = sol[1];
    if (opt.estimate_bias) {
      const Vec3 ba = R_S_E * sol.segment<3>(2);
      for (int k = 0; k < 3; ++k) q.ba[k] = ba[k];
    }
  }
  const Vec3 e = euler_xyz_from_rotation(R_S_E.transpose());
  for (int k = 0; k < 3; ++k) q.e[k] = e[k];
}

}  // namespace

core::Vec3 euler_xyz_from_rotation(const core::Mat3& R) {
  // R = Rx(a) Ry(b) Rz(c): R02 = sin b, R12 = -sin a cos b, R22 = cos a cos b,
  // R01 = -cos b sin c, R00 = cos b cos c.
  const double b = std::asin(std::clamp(R(0, 2), -1.0, 1.0));
  return {std::atan2(-R(1, 2), R(2, 2)), b, std::atan2(-R(0, 1), R(0, 0))};
}

ImuCalibResult calibrate_imu(const core::Model& model, const LogData& log,
                             const core::ImuMountingConfig& nominal, const ImuCalibOptions& opt,
                             std::ostream* progress) {
  const auto t_start = Clock::now();
  if (log.joints.empty())
    throw CalibError("log '" + log.path + "' has no " + kJointsChannel +
                     " messages (joints_t): the encoders are needed for the modelled signals");
  if (log.imu.empty())
    throw CalibError("log '" + log.path + "' has no " + kImuChannel +
                     " messages (imu_t): nothing to calibrate against");
  const PlatformTrajectory tr = platform_trajectory(model, log.joints, opt.trajectory);
  const std::size_t n = tr.size();
  const double h = tr.h_s;
  const double margin = opt.trim_s / h + (opt.estimate_time_offset ? opt.max_time_offset_s / h : 0.0);

  std::vector<double> grid_data(9 * n);
  for (std::size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      grid_data[9 * i + k] = tr.x[i][k];
      grid_data[9 * i + 3 + k] = tr.xd[i][k];
      grid_data[9 * i + 6 + k] = tr.xdd[i][k];
    }
  const Grid grid(grid_data.data(), 0, static_cast<int>(n));
  const Interp interp(grid);

  // Pair IMU samples with the joint time grid by utime.
  std::vector<ImuResidual> res;
  double a_max = 0.0, w_max = 0.0;
  for (const ImuSample& m : log.imu) {
    const double s = 1e-6 * static_cast<double>(m.utime - tr.t0_us) / h;
    if (s < margin || s > static_cast<double>(n - 1) - margin) continue;
    if (!tr.valid[static_cast<std::size_t>(std::lround(s))]) continue;  // near dropped joints
    ImuResidual r{&interp, s, 1.0 / h, 0.0, 0.0, m.omega_S_radps, m.f_S_mps2,
                  model.config().dynamics.gravity_mps2};
    a_max = std::max(a_max, m.f_S_mps2.cwiseAbs().maxCoeff());
    w_max = std::max(w_max, m.omega_S_radps.cwiseAbs().maxCoeff());
    res.push_back(r);
  }
  const double duration = res.size() > 1 ? 1e-6 * static_cast<double>(log.imu.back().utime -
                                                                       log.imu.front().utime)
                                         : 0.0;
  const double span = static_cast<double>(res.size()) * h;
  if (span < opt.min_duration_s) {
    std::ostringstream s;
    s << "log too short: " << res.size() << " IMU samples overlap the joint samples after trimming "
      << opt.trim_s << " s at each end (" << span << " s); at least " << opt.min_duration_s
      << " s are needed";
    throw CalibError(s.str());
  }
  if (!(a_max > 0.0))
    throw CalibError("accelerometer signals on " + std::string(kImuChannel) +
                     " are all zero (not even gravity): IMU not connected?");
  for (auto& r : res) {
    r.inv_a = 1.0 / a_max;  // eq. (10): a_max, omega_max from the measured data
    r.inv_w = w_max > 0.0 ? 1.0 / w_max : 1.0;  // no rotation: the excitation gate below reports
  }

  // Excitation gates on the encoder-side motion inside the fitted window.
  double max_w = 0.0, max_wd = 0.0, acc2 = 0.0;
  for (const auto& r : res) {
    const std::size_t i = static_cast<std::size_t>(std::lround(r.s));
    max_w = std::max(max_w, std::abs(tr.xd[i][2]));
    max_wd = std::max(max_wd, std::abs(tr.xdd[i][2]));
    acc2 += tr.xdd[i].head<2>().squaredNorm();
  }
  const double acc_rms = std::sqrt(acc2 / static_cast<double>(res.size()));
  if (max_w < opt.min_omega_radps || max_wd < opt.min_alpha_radps2) {
    std::ostringstream s;
    s << "motion not exciting enough: the platform barely rotates (max |phid| = " << max_w
      << " rad/s, need >= " << opt.min_omega_radps << "; max |phidd| = " << max_wd
      << " rad/s^2, need >= " << opt.min_alpha_radps2
      << "), so the IMU position (E)p_S is not observable from this motion";
    throw CalibError(s.str());
  }
  if (acc_rms < opt.min_accel_mps2) {
    std::ostringstream s;
    s << "motion not exciting enough: RMS in-plane platform acceleration " << acc_rms
      << " m/s^2 < " << opt.min_accel_mps2
      << " m/s^2, so the IMU's rotation about z is not observable from this motion";
    throw CalibError(s.str());
  }

  ImuCalibResult out;
  out.n_samples = res.size();
  out.duration_s = duration;
  out.a_max_mps2 = a_max;
  out.omega_max_radps = w_max;

  Params nom;
  for (int k = 0; k < 3; ++k) {
    nom.p[k] = nominal.position_m[k];
    nom.e[k] = nominal.euler_xyz_deg[k] * core::kDegToRad;
  }
  out.before = quality(res, nom);

  Params q = nom;
  closed_form_guess(res, opt, q);
  for (int k = 0; k < 3; ++k) {
    out.initial.position_m[k] = q.p[k];
    out.initial.euler_xyz_deg[k] = q.e[k] * kRadToDeg;
  }
  out.cost_initial = half_cost(res, q);
  if (progress)
    *progress << "closed-form guess: p = [" << Eigen::Map<Vec3>(q.p).transpose() * 1e3
              << "] mm, euler = [" << Eigen::Map<Vec3>(q.e).transpose() * kRadToDeg
              << "] deg, cost " << out.cost_initial << "\n";

  // Robust loss scale from the residuals at the initial guess (median absolute deviation).
  double huber = 0.0;
  if (opt.robust) {
    std::vector<double> absr;
    absr.reserve(6 * res.size());
    double r[6];
    for (const auto& f : res) {
      f(q.p, q.e, q.bg, q.ba, q.dt, r);
      for (double v : r) absr.push_back(std::abs(v));
    }
    std::nth_element(absr.begin(), absr.begin() + absr.size() / 2, absr.end());
    huber = std::max(3.0 * 1.4826 * absr[absr.size() / 2], 1e-9);
  }

  ceres::Problem::Options popt;
  popt.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  popt.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  std::unique_ptr<ceres::LossFunction> loss(opt.robust ? new ceres::HuberLoss(huber) : nullptr);
  for (const auto& f : res) {
    auto* cf = new ceres::AutoDiffCostFunction<ImuResidual, 6, 3, 3, 3, 3, 1>(new ImuResidual(f));
    problem.AddResidualBlock(cf, loss.get(), q.p, q.e, q.bg, q.ba, q.dt);
  }
  // (E)p_S,z does not enter eqs. (8)-(9) of the planar robot: hold it.
  problem.SetManifold(q.p, new ceres::SubsetManifold(3, {2}));
  if (!opt.estimate_bias) {
    problem.SetParameterBlockConstant(q.bg);
    problem.SetParameterBlockConstant(q.ba);
  }
  if (!opt.estimate_time_offset) {
    problem.SetParameterBlockConstant(q.dt);
  } else {
    problem.SetParameterLowerBound(q.dt, 0, -opt.max_time_offset_s);
    problem.SetParameterUpperBound(q.dt, 0, opt.max_time_offset_s);
  }

  SolveStats st;
  const ceres::Solver::Summary summary = solve_least_squares(problem, opt.max_iterations, progress,
                                                             /*show_step=*/true, "IMU calibration", st);
  out.solve_time_s = st.solve_time_s;
  out.iterations = st.iterations;
  out.cost_final = summary.final_cost;

  // Standard deviations: Ceres gives (J^T J)^-1 for unit residual variance; scale it by the
  // residual variance estimate, since eq. (10) normalises by signal maxima, not noise.
  std::vector<std::pair<const double*, const double*>> blocks = {{q.p, q.p}, {q.e, q.e}};
  if (opt.estimate_bias) {
    blocks.push_back({q.bg, q.bg});
    blocks.push_back({q.ba, q.ba});
  }
  if (opt.estimate_time_offset) blocks.push_back({q.dt, q.dt});
  ceres::Covariance::Options copt;
  copt.algorithm_type = ceres::DENSE_SVD;
  copt.num_threads = 2;
  ceres::Covariance cov(copt);
  if (!cov.Compute(blocks, &problem))
    throw CalibError(
        "IMU mounting not observable from this motion: the eq. (10) Jacobian is rank-deficient "
        "(excite rotation and in-plane acceleration in more than one direction)");
  const int n_free = 5 + (opt.estimate_bias ? 6 : 0) + (opt.estimate_time_offset ? 1 : 0);
  const double dof = std::max(1.0, 6.0 * static_cast<double>(res.size()) - n_free);
  const double s2 = 2.0 * summary.final_cost / dof;
  auto stdev = [&](const double* blk, int size, Vec3& out_std, double scale) {
    double C[9] = {0};
    cov.GetCovarianceBlock(blk, blk, C);
    for (int k = 0; k < size; ++k) out_std[k] = std::sqrt(std::max(0.0, C[k * size + k] * s2)) * scale;
  };
  stdev(q.p, 3, out.std_position_m, 1.0);
  stdev(q.e, 3, out.std_euler_deg, kRadToDeg);
  if (opt.estimate_bias) {
    stdev(q.bg, 3, out.std_gyro_bias_radps, 1.0);
    stdev(q.ba, 3, out.std_accel_bias_mps2, 1.0);
  }
  if (opt.estimate_time_offset) {
    double C = 0.0;
    cov.GetCovarianceBlock(q.dt, q.dt, &C);
    out.std_time_offset_s = std::sqrt(std::max(0.0, C * s2));
  }

  for (int k = 0; k < 3; ++k) {
    out.mounting.position_m[k] = q.p[k];
    out.mounting.euler_xyz_deg[k] = q.e[k] * kRadToDeg;
    out.gyro_bias_radps[k] = q.bg[k];
    out.accel_bias_mps2[k] = q.ba[k];
  }
  out.time_offset_s = q.dt[0];
  out.after = quality(res, q);
  out.total_time_s = std::chrono::duration<double>(Clock::now() - t_start).count();

  const double sp = std::max(out.std_position_m[0], out.std_position_m[1]);
  const double se = out.std_euler_deg.maxCoeff();
  if (sp > opt.max_std_position_m || se > opt.max_std_angle_deg) {
    std::ostringstream s;
    s << "IMU mounting not observable enough from this motion: std dev position " << sp * 1e3
      << " mm (limit " << opt.max_std_position_m * 1e3 << "), angles " << se << " deg (limit "
      << opt.max_std_angle_deg << "); record a longer log with more rotation";
    throw CalibError(s.str());
  }
  return out;
}

void print_report(const ImuCalibResult& r, const ImuCalibOptions& opt, std::ostream& os) {
  auto v3 = [&](const Vec3& v, double sc, int prec) {
    std::ostringstream s;
    s << std::fixed << std::setprecision(prec) << "[" << v[0] * sc << ", " << v[1] * sc << ", "
      << v[2] * sc << "]";
    return s.str();
  };
  os << "IMU calibration (eq. 10) from " << r.n_samples << " samples (" << std::fixed
     << std::setprecision(2) << r.n_samples * 1e-3 << " s at 1 kHz), a_max = " << r.a_max_mps2
     << " m/s^2, omega_max = " << r.omega_max_radps << " rad/s\n";
  os << "  initial guess  p = " << v3(r.initial.position_m, 1e3, 3) << " mm, euler = "
     << v3(r.initial.euler_xyz_deg, 1.0, 4) << " deg\n";
  os << "  result         p = " << v3(r.mounting.position_m, 1e3, 3) << " mm  (std "
     << v3(r.std_position_m, 1e3, 4) << " mm; z held: not observable for a planar robot)\n";
  os << "                 euler = " << v3(r.mounting.euler_xyz_deg, 1.0, 4) << " deg  (std "
     << v3(r.std_euler_deg, 1.0, 5) << " deg)\n";
  if (opt.estimate_bias) {
    os << "  gyro bias      " << v3(r.gyro_bias_radps, kRadToDeg, 4) << " deg/s (std "
       << v3(r.std_gyro_bias_radps, kRadToDeg, 4) << ")\n";
    os << "  accel bias     " << v3(r.accel_bias_mps2, 1.0, 5) << " m/s^2 (std "
       << v3(r.std_accel_bias_mps2, 1.0, 5) << ")\n";
  }
  if (opt.estimate_time_offset)
    os << "  time offset    " << std::setprecision(4) << r.time_offset_s * 1e3 << " ms (std "
       << r.std_time_offset_s * 1e3 << " ms; IMU lags the encoders by this)\n";
  os << "  cost (eq.10/2) initial guess " << std::scientific << std::setprecision(4)
     << r.cost_initial << " -> final " << r.cost_final << std::fixed << "\n";
  os << "  solver: " << r.iterations << " iterations, " << std::setprecision(3) << r.solve_time_s
     << " s; total " << r.total_time_s << " s\n";
  const char* names[6] = {"gyro x", "gyro y", "gyro z", "accel x", "accel y", "accel z"};
  os << "  channel   NRMSE before  after    SNR before  after [dB]\n";
  for (int c = 0; c < 6; ++c)
    os << "  " << std::left << std::setw(8) << names[c] << std::right << std::setprecision(5)
       << std::setw(12) << r.before[c].nrmse << std::setw(10) << r.after[c].nrmse
       << std::setprecision(1) << std::setw(11) << r.before[c].snr_db << std::setw(8)
       << r.after[c].snr_db << "\n";
  os << std::defaultfloat;
}

}  // namespace reflex::calib
