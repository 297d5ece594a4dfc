#include "reflex/calib/excitation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <vector>

#include <ceres/ceres.h>
#include <Eigen/Eigenvalues>

#include "reflex/calib/dyn_ident.h"
#include "reflex/calib/log_data.h"

namespace reflex::calib {

namespace {

using core::Mat3P;
using core::Vec3;
using core::VecP;
using Clock = std::chrono::steady_clock;
using MatPP = Eigen::Matrix<double, core::kNumParams, core::kNumParams>;
constexpr double kPi = 3.14159265358979323846;
constexpr int kP = core::kNumParams;

using core::smoothstep;  // the FourierTrajectory window

// log cond of the column-normalised G = sum Y^T Y over the free parameters (a fixed one's row
// and column become the identity, as in identify_dynamics); +inf if singular.
double log_condition_scaled(MatPP G, bool fix_platform_mass) {
  if (fix_platform_mass) {
    G.row(3).setZero();
    G.col(3).setZero();
    G(3, 3) = 1.0;
  }
  VecP d;
  for (int j = 0; j < kP; ++j) {
    if (!(G(j, j) > 0.0)) return std::numeric_limits<double>::infinity();
    d[j] = 1.0 / std::sqrt(G(j, j));
  }
  const MatPP Gs = d.asDiagonal() * G * d.asDiagonal();
  Eigen::SelfAdjointEigenSolver<MatPP> es(Gs, Eigen::EigenvaluesOnly);
  const auto ev = es.eigenvalues();
  if (!(ev[0] > 0.0)) return std::numeric_limits<double>::infinity();
  return 0.5 * std::log(ev[kP - 1] / ev[0]);
}

double sq_pos(double v) { return v > 0.0 ? v * v : 0.0; }

// The design problem. Variables z (6 per harmonic: sin x, y, phi, cos x, y, phi), scaled by the
// amplitude so that they are O(1): a_k = S .* z.
class Criterion {
 public:
  Criterion(const core::Model& model, const ExcitationOptions& opt) : model_(model), opt_(opt) {
    const core::FourierConfig& f = opt.fourier;
    H_ = std::max(1, f.harmonics);
    S_ = f.amplitude.cwiseMax(Vec3::Constant(1e-3));
    w0_ = 2.0 * kPi * f.base_frequency_hz;
    const double P = 1.0 / f.base_frequency_hz;
    const int N = std::max(16, opt.samples_per_period);
    // Period samples carry the criterion and the limits; the two window ramps only the limits
    // (there the window's own derivatives add to speed and acceleration).
    for (int i = 0; i < N; ++i) add_sample(P * i / N, true);
    const int nr = std::max(8, N / 4);
    for (int i = 0; i <= nr; ++i) {
      add_sample(f.ramp_s * i / nr, false);
      add_sample(f.duration_s - f.ramp_s * i / nr, false);
    }
  }

  int num_variables() const { return 6 * H_; }

  void coefficients(const double* z, std::vector<Vec3>& a, std::vector<Vec3>& b) const {
    a.assign(H_, Vec3::Zero());
    b.assign(H_, Vec3::Zero());
    for (int k = 0; k < H_; ++k)
      for (int j = 0; j < 3; ++j) {
        a[k][j] = S_[j] * z[6 * k + j];
        b[k][j] = S_[j] * z[6 * k + 3 + j];
      }
  }
  void variables(const std::vector<Vec3>& a, const std::vector<Vec3>& b, double* z) const {
    for (int k = 0; k < H_; ++k)
      for (int j = 0; j < 3; ++j) {
        z[6 * k + j] = a[k][j] / S_[j];
        z[6 * k + 3 + j] = b[k][j] / S_[j];
      }
  }

  // Cost log cond + weight * penalty; the parts on request.
  double cost(const double* z, double* log_cond = nullptr, double* penalty = nullptr) const {
    const core::LimitsConfig& L = model_.config().limits;
    const core::MotionLimits& M = opt_.limits;
    const double m = opt_.limit_margin;
    const double r_lim = L.max_radius_m - opt_.radius_margin_m;
    const double phi_lim = L.max_phi_rad - opt_.angle_margin_rad;
    const double dk_lim = L.min_det_dk + opt_.det_margin, ik_lim = L.min_det_ik + opt_.det_margin;
    const double qa_lo = L.q_a_min_rad + opt_.angle_margin_rad;
    const double qa_hi = L.q_a_max_rad - opt_.angle_margin_rad;
    const double qa_range = L.q_a_max_rad - L.q_a_min_rad;
    MatPP G = MatPP::Zero();
    double pen = 0.0;
    core::Workspace ws;
    Mat3P Y;
    for (const Sample& s : samples_) {
      Vec3 g = Vec3::Zero(), gd = Vec3::Zero(), gdd = Vec3::Zero();
      for (int k = 0; k < H_; ++k) {
        const double w = w0_ * (k + 1);
        Vec3 a, b;
        for (int j = 0; j < 3; ++j) {
          a[j] = S_[j] * z[6 * k + j];
          b[j] = S_[j] * z[6 * k + 3 + j];
        }
        const double sn = s.sn[k], cs = s.cs[k];
        g += a * sn + b * (cs - 1.0);
        gd += w * (a * cs - b * sn);
        gdd += -w * w * (a * sn + b * cs);
      }
      const Vec3 x = opt_.fourier.center + s.w * g;
      const Vec3 xd = s.wd * g + s.w * gd;
      const Vec3 xdd = s.wdd * g + 2.0 * s.wd * gd + s.w * gdd;
      pen += sq_pos(xd.head<2>().norm() / (m * M.max_speed_mps) - 1.0);
      pen += sq_pos(xdd.head<2>().norm() / (m * M.max_accel_mps2) - 1.0);
      pen += sq_pos(std::abs(xd[2]) / (m * M.max_rate_radps) - 1.0);
      pen += sq_pos(std::abs(xdd[2]) / (m * M.max_angacc_radps2) - 1.0);
      pen += sq_pos(x.head<2>().norm() / r_lim - 1.0);
      pen += sq_pos(std::abs(x[2]) / phi_lim - 1.0);
      if (!model_.kinematics(x, xd, ws)) {
        pen += 1.0 + sq_pos(x.head<2>().norm() / r_lim);  // unreachable: steep, pushes inwards
        continue;
      }
      pen += sq_pos(1.0 - ws.det_dk / dk_lim) + sq_pos(1.0 - ws.det_ik / ik_lim);
      for (int c = 0; c < core::kNumChains; ++c) {
        const double qa = ws.q[3 * c];
        pen += sq_pos((qa - qa_hi) / qa_range) + sq_pos((qa_lo - qa) / qa_range);
      }
      if (s.criterion) {
        model_.regressor_tau(ws, xdd, Y);
        G.noalias() += Y.transpose() * Y;
      }
    }
    double lc = log_condition_scaled(G, opt_.fix_platform_mass);
    if (!std::isfinite(lc)) lc = 50.0;  // rank-deficient: worse than any real value
    if (log_cond) *log_cond = lc;
    if (penalty) *penalty = pen;
    return lc + opt_.penalty_weight * pen;
  }

 private:
  struct Sample {
    std::vector<double> sn, cs;
    double w = 1.0, wd = 0.0, wdd = 0.0;
    bool criterion = false;
  };
  void add_sample(double t, bool criterion) {
    Sample s;
    s.criterion = criterion;
    s.sn.resize(H_);
    s.cs.resize(H_);
    for (int k = 0; k < H_; ++k) {
      s.sn[k] = std::sin(w0_ * (k + 1) * t);
      s.cs[k] = std::cos(w0_ * (k + 1) * t);
    }
    if (!criterion) {
      // The FourierTrajectory window at t (criterion samples use the steady series, w = 1).
      const double T = opt_.fourier.duration_s, r = opt_.fourier.ramp_s;
      double s1, s1d, s1dd, s2, s2d, s2dd;
      smoothstep(t / r, s1, s1d, s1dd);
      smoothstep((T - t) / r, s2, s2d, s2dd);
      s.w = s1 * s2;
      s.wd = (s1d * s2 - s1 * s2d) / r;
      s.wdd = (s1dd * s2 - 2.0 * s1d * s2d + s1 * s2dd) / (r * r);
    }
    samples_.push_back(std::move(s));
  }

  const core::Model& model_;
  const ExcitationOptions& opt_;
  int H_ = 1;
  Vec3 S_ = Vec3::Ones();
  double w0_ = 1.0;
  std::vector<Sample> samples_;
};

// Central-difference gradient of the criterion (a few hundred kinematics per evaluation: cheap
// enough, and the penalties' kinks are only C1, which rules out higher-order tricks anyway).
class CriterionFunction : public ceres::FirstOrderFunction {
 public:
  explicit CriterionFunction(const Criterion& c) : c_(c) {}
  int NumParameters() const override { return c_.num_variables(); }
  bool Evaluate(const double* z, double* cost, double* gradient) const override {
    *cost = c_.cost(z);
    if (!std::isfinite(*cost)) return false;
    if (gradient) {
      const int n = c_.num_variables();
      std::vector<double> zz(z, z + n);
      for (int i = 0; i < n; ++i) {
        const double h = 1e-6 * std::max(1.0, std::abs(z[i]));
        zz[i] = z[i] + h;
        const double fp = c_.cost(zz.data());
        zz[i] = z[i] - h;
        const double fm = c_.cost(zz.data());
        zz[i] = z[i];
        gradient[i] = (fp - fm) / (2.0 * h);
      }
    }
    return true;
  }

 private:
  const Criterion& c_;
};

class Progress : public ceres::IterationCallback {
 public:
  Progress(std::ostream* os, int start, int starts) : os_(os), start_(start), starts_(starts) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (os_ && s.iteration % 10 == 0)
      *os_ << "  start " << start_ + 1 << "/" << starts_ << "  iter " << std::setw(3) << s.iteration
           << "  cost " << std::scientific << std::setprecision(4) << s.cost << "  |grad| "
           << std::setprecision(2) << s.gradient_max_norm << std::defaultfloat << std::endl;
    return ceres::SOLVER_CONTINUE;
  }

 private:
  std::ostream* os_;
  int start_, starts_;
};

std::string check_all(const core::Model& model, const core::FourierTrajectory& tr,
                      const core::MotionLimits& lim) {
  std::string why = core::check_trajectory(model, tr);
  if (why.empty()) why = core::check_motion_limits(tr, lim);
  return why;
}

}  // namespace

ExcitationQuality excitation_quality(const core::Model& model, const core::FourierTrajectory& tr,
                                     const ExcitationOptions& opt) {
  ExcitationQuality q;
  q.min_det_dk = q.min_det_ik = std::numeric_limits<double>::infinity();
  const double T = tr.duration(), h = 1e-3;
  const double t_id0 = opt.trim_s, t_id1 = (1.0 - opt.holdout_fraction) * T;
  MatPP G = MatPP::Zero();
  core::Workspace ws;
  core::TrajectorySample s;
  Mat3P Y;
  const long n = static_cast<long>(std::ceil(T / h));
  for (long i = 0; i <= n; ++i) {
    const double t = std::min(T, i * h);
    tr.eval(t, s);
    q.v_max = std::max(q.v_max, s.xd.head<2>().norm());
    q.a_max = std::max(q.a_max, s.xdd.head<2>().norm());
    q.w_max = std::max(q.w_max, std::abs(s.xd[2]));
    q.alpha_max = std::max(q.alpha_max, std::abs(s.xdd[2]));
    q.max_radius = std::max(q.max_radius, s.x.head<2>().norm());
    q.max_abs_phi = std::max(q.max_abs_phi, std::abs(s.x[2]));
    if (!model.kinematics(s.x, s.xd, ws)) continue;
    q.min_det_dk = std::min(q.min_det_dk, ws.det_dk);
    q.min_det_ik = std::min(q.min_det_ik, ws.det_ik);
    if (t >= t_id0 && t <= t_id1) {
      model.regressor_tau(ws, s.xdd, Y);
      G.noalias() += Y.transpose() * Y;
    }
  }
  q.condition_scaled = std::exp(log_condition_scaled(G, opt.fix_platform_mass));
  if (opt.fix_platform_mass) {
    G.row(3).setZero();
    G.col(3).setZero();
    G(3, 3) = 1.0;
  }
  const MatPP C = G.ldlt().solve(MatPP::Identity());
  for (int j = 0; j < kP; ++j) q.predicted_std[j] = opt.torque_noise_Nm * std::sqrt(std::max(0.0, C(j, j)));
  if (opt.fix_platform_mass) q.predicted_std[3] = 0.0;
  {
    // The criterion's own figure: one period of the steady series.
    core::FourierConfig f = tr.config();
    ExcitationOptions o = opt;
    o.fourier = f;
    const Criterion crit(model, o);
    std::vector<double> z(crit.num_variables());
    crit.variables(tr.sin_coeffs(), tr.cos_coeffs(), z.data());
    double lc = 0.0;
    crit.cost(z.data(), &lc);
    q.condition_period = std::exp(lc);
  }
  return q;
}

ExcitationResult optimise_excitation(const core::Model& model, const ExcitationOptions& opt,
                                     std::ostream* progress) {
  const auto t0 = Clock::now();
  const core::FourierConfig& f = opt.fourier;
  if (!(f.base_frequency_hz > 0.0) || f.harmonics < 1 || !(f.duration_s > 2.0 * f.ramp_s) ||
      !(f.ramp_s > 0.0))
    throw CalibError("excitation: need base frequency > 0, harmonics >= 1, ramp > 0 and "
                     "duration > 2 ramps");
  if (!(opt.limit_margin > 0.0 && opt.limit_margin <= 1.0))
    throw CalibError("excitation: limit margin must lie in (0, 1]");
  const Criterion crit(model, opt);
  const int n = crit.num_variables();
  ExcitationResult out;
  out.fourier = f;
  out.fourier.sin_coeffs.clear();
  out.fourier.cos_coeffs.clear();
  {
    const core::FourierTrajectory random(out.fourier, opt.limits);
    out.start = excitation_quality(model, random, opt);
    if (progress)
      *progress << "random start (seed " << f.seed << "): condition number "
                << std::setprecision(4) << out.start.condition_scaled << " (identification part), "
                << out.start.condition_period << " (one period)" << std::endl;
  }
  double best = std::numeric_limits<double>::infinity();
  std::vector<double> z_best;
  for (int st = 0; st < std::max(1, opt.starts); ++st) {
    core::FourierConfig fs = out.fourier;
    fs.seed = f.seed + static_cast<std::uint64_t>(st);
    const core::FourierTrajectory random(fs, opt.limits);
    std::vector<double> z(n);
    crit.variables(random.sin_coeffs(), random.cos_coeffs(), z.data());
    ceres::GradientProblem problem(new CriterionFunction(crit));
    ceres::GradientProblemSolver::Options so;
    so.line_search_direction_type = ceres::LBFGS;
    so.max_num_iterations = opt.max_iterations;
    so.function_tolerance = 1e-9;
    so.gradient_tolerance = 1e-9;
    so.parameter_tolerance = 1e-10;
    Progress cb(progress, st, opt.starts);
    so.callbacks.push_back(&cb);
    ceres::GradientProblemSolver::Summary sum;
    ceres::Solve(so, problem, z.data(), &sum);
    double lc = 0.0, pen = 0.0;
    const double c = crit.cost(z.data(), &lc, &pen);
    if (progress)
      *progress << "  start " << st + 1 << " (seed " << fs.seed << "): " << sum.iterations.size() - 1
                << " iterations, condition number (one period) " << std::setprecision(4)
                << std::exp(lc) << ", limit penalty " << std::scientific << std::setprecision(2)
                << pen << std::defaultfloat << std::endl;
    out.iterations += static_cast<int>(sum.iterations.size()) - 1;
    if (c < best) {
      best = c;
      z_best = z;
      out.best_start = st;
    }
  }
  // Exact limits at 1 kHz; the penalties allow small excursions past the margins, so shrink
  // towards the centre until none is left.
  crit.coefficients(z_best.data(), out.fourier.sin_coeffs, out.fourier.cos_coeffs);
  std::string why;
  for (int i = 0; i < 60; ++i) {
    const core::FourierTrajectory tr(out.fourier, opt.limits);
    why = check_all(model, tr, opt.limits);
    if (why.empty()) break;
    out.shrink *= 0.98;
    for (auto& a : out.fourier.sin_coeffs) a *= 0.98;
    for (auto& b : out.fourier.cos_coeffs) b *= 0.98;
  }
  if (!why.empty())
    throw CalibError("excitation: the optimised trajectory stays outside the limits: " + why);
  const core::FourierTrajectory tr(out.fourier, opt.limits);
  out.optimised = excitation_quality(model, tr, opt);
  out.time_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return out;
}

void print_report(const ExcitationResult& r, std::ostream& os) {
  auto line = [&os](const char* name, const ExcitationQuality& q) {
    os << "  " << std::left << std::setw(10) << name << std::right << std::scientific
       << std::setprecision(3) << std::setw(11) << q.condition_scaled << std::setw(11)
       << q.condition_period << std::fixed << std::setprecision(2) << std::setw(8) << q.v_max
       << std::setw(7) << q.a_max << std::setw(7) << q.w_max / core::kDegToRad << std::setw(8)
       << q.alpha_max / core::kDegToRad << std::setprecision(3) << std::setw(7) << q.max_radius
       << std::setprecision(1) << std::setw(6) << q.max_abs_phi / core::kDegToRad
       << std::setprecision(3) << std::setw(7) << q.min_det_dk << std::setw(7) << q.min_det_ik
       << std::defaultfloat << "\n";
  };
  os << "Excitation: condition number of the column-normalised regressor (theta1..3, 5 + "
        "friction; theta4 held)\n"
     << "  trajectory    cond(id)  cond(period)  v m/s a m/s2  w d/s  al d/s2  r m   |phi|d  "
        "det_dk det_ik\n";
  line("random", r.start);
  line("optimised", r.optimised);
  os << "  best of the starts: " << r.best_start + 1 << ", " << r.iterations
     << " L-BFGS iterations in all, shrink " << std::setprecision(3) << r.shrink << ", "
     << r.time_s << " s\n";
  os << "  predicted 1-sigma from torque noise alone   random      optimised\n";
  for (int j = 0; j < kP; ++j)
    os << "    " << std::left << std::setw(26) << param_name(j) << std::right << std::scientific
       << std::setprecision(2) << std::setw(12) << r.start.predicted_std[j] << std::setw(12)
       << r.optimised.predicted_std[j] << std::defaultfloat << "\n";
}

std::string excitation_yaml(const ExcitationResult& r, const core::MotionLimits& lim) {
  const core::FourierConfig& f = r.fourier;
  std::ostringstream s;
  s << std::setprecision(9);
  s << "trajectory:\n"
    << "  type: fourier\n"
    << "  max_speed_mps: " << lim.max_speed_mps << "\n"
    << "  max_accel_mps2: " << lim.max_accel_mps2 << "\n"
    << "  max_rate_dps: " << lim.max_rate_radps / core::kDegToRad << "\n"
    << "  max_angacc_dps2: " << lim.max_angacc_radps2 / core::kDegToRad << "\n"
    << "  fourier:\n"
    << "    center_m: [" << f.center[0] << ", " << f.center[1] << "]\n"
    << "    center_phi_deg: " << f.center[2] / core::kDegToRad << "\n"
    << "    base_frequency_hz: " << f.base_frequency_hz << "\n"
    << "    harmonics: " << f.sin_coeffs.size() << "\n"
    << "    duration_s: " << f.duration_s << "\n"
    << "    ramp_s: " << f.ramp_s << "\n";
  auto coeffs = [&](const char* key, const std::vector<Vec3>& c) {
    s << "    " << key << ":   # [x m, y m, phi deg] per harmonic\n      [";
    for (std::size_t k = 0; k < c.size(); ++k) {
      s << c[k][0] << ", " << c[k][1] << ", " << c[k][2] / core::kDegToRad;
      s << (k + 1 < c.size() ? ",\n       " : "]\n");
    }
  };
  coeffs("sin_m_m_deg", f.sin_coeffs);
  coeffs("cos_m_m_deg", f.cos_coeffs);
  return s.str();
}

}  // namespace reflex::calib
