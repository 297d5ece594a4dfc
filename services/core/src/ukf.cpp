// UKF on the EKF's model: sigma-point measurement update, exact linear prediction. See ukf.h.
#include "reflex/core/ukf.h"

#include <cmath>

namespace reflex::core {

template <int NX>
Ukf<NX>::Ukf(const EkfConfig& cfg, const ImuMountingConfig& mounting, const Vec3& g_0_mps2)
    : model_(cfg, mounting, g_0_mps2) {
  const double a2 = cfg.ukf_alpha * cfg.ukf_alpha;
  const double c = a2 * (NX + cfg.ukf_kappa);  // NX + lambda, > 0 for alpha > 0, kappa >= 0
  const double lambda = c - NX;
  gamma_ = std::sqrt(c);
  wm0_ = lambda / c;
  wc0_ = wm0_ + 1.0 - a2 + cfg.ukf_beta;
  wi_ = 0.5 / c;
}

template <int NX>
template <std::size_t NYS>
bool Ukf<NX>::transform(const State& s, const std::array<int, NYS>& rows,
                        Eigen::Matrix<double, static_cast<int>(NYS), 1>& y_hat,
                        Eigen::Matrix<double, static_cast<int>(NYS), static_cast<int>(NYS)>& Pyy,
                        Eigen::Matrix<double, NX, static_cast<int>(NYS)>& Pxy) const {
  constexpr int N = static_cast<int>(NYS);
  const Eigen::LLT<MatX> llt(s.P);
  if (llt.info() != Eigen::Success) return false;
  const MatX L = llt.matrixL();
  VecY y;
  Eigen::Matrix<double, N, 1> Y0;
  Eigen::Matrix<double, N, NX> Yp, Ym;
  model_.output(s.x, y);
  for (int i = 0; i < N; ++i) Y0[i] = y[rows[i]];
  for (int j = 0; j < NX; ++j) {
    const VecX d = gamma_ * L.col(j);
    model_.output(s.x + d, y);
    for (int i = 0; i < N; ++i) Yp(i, j) = y[rows[i]];
    model_.output(s.x - d, y);
    for (int i = 0; i < N; ++i) Ym(i, j) = y[rows[i]];
  }
  // Mean relative to Y0 (Wm0 + 2 NX Wi = 1): no cancellation when Wm0 is large and negative
  // (small alpha).
  y_hat = Y0 + wi_ * ((Yp.colwise() - Y0) + (Ym.colwise() - Y0)).rowwise().sum();
  const Eigen::Matrix<double, N, NX> Dp = Yp.colwise() - y_hat;
  const Eigen::Matrix<double, N, NX> Dm = Ym.colwise() - y_hat;
  const Eigen::Matrix<double, N, 1> D0 = Y0 - y_hat;
  Pyy = wc0_ * D0 * D0.transpose() + wi_ * (Dp * Dp.transpose() + Dm * Dm.transpose());
  // chi_{+-j} - x = +-gamma L_j and chi_0 - x = 0, so sum Wc_i (chi_i - x)(Y_i - y_hat)^T
  // = Wi gamma L (Yp - Ym)^T.
  Pxy = (wi_ * gamma_) * L * (Yp - Ym).transpose();
  return true;
}

template <int NX>
bool Ukf<NX>::output_moments(const State& s, VecY& y_hat, MatY& Pyy, MatXY& Pxy) const {
  static constexpr std::array<int, kNy> rows{0, 1, 2, 3, 4, 5, 6, 7, 8};
  return transform(s, rows, y_hat, Pyy, Pxy);
}

template <int NX>
template <std::size_t NYS>
bool Ukf<NX>::update_rows(State& s, const std::array<int, NYS>& rows, const VecY& y) const {
  constexpr int N = static_cast<int>(NYS);
  // A non-finite state would pass the Cholesky (NaN compares false) and spread into everything.
  if (!s.x.allFinite() || !s.P.allFinite()) return false;
  Eigen::Matrix<double, N, 1> y_hat;
  Eigen::Matrix<double, N, N> S;
  Eigen::Matrix<double, NX, N> Pxy;
  if (!transform(s, rows, y_hat, S, Pxy)) return false;
  const VecY& R = model_.measurement_noise();
  Eigen::Matrix<double, N, 1> innov;
  for (int i = 0; i < N; ++i) {
    S(i, i) += R[rows[i]];
    innov[i] = y[rows[i]] - y_hat[i];
  }
  // K^T = S^-1 Pxy^T by Cholesky of S (symmetric positive definite), no inverse.
  const Eigen::LLT<Eigen::Matrix<double, N, N>> llt(S);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix<double, NX, N> K = llt.solve(Pxy.transpose()).transpose();
  const VecX x = s.x + K * innov;
  MatX P = s.P - K * S * K.transpose();
  P = 0.5 * (P + P.transpose()).eval();
  if (!x.allFinite() || !P.allFinite()) return false;
  s.x = x;
  s.P = P;
  return true;
}

template <int NX>
bool Ukf<NX>::update(State& s, const EkfMeasurement& m) const {
  if (m.has_pose && !m.x_E.allFinite()) return false;
  if (m.has_imu && (!m.omega_S_radps.allFinite() || !m.f_S_mps2.allFinite())) return false;
  return with_measured_rows(m, [&](const auto& rows, const VecY& y) { return update_rows(s, rows, y); });
}

template class Ukf<9>;
template class Ukf<15>;

}  // namespace reflex::core
