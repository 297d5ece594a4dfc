// Unscented Kalman filter on the EKF's model (paper Sec. VI names it as the next step): the same
// state, transition and output model (filter_model.h, eqs. 6-9, with or without the bias
// states), so the estimator can run either (config ekf.kind).
//
// Prediction: the transition is linear, and the unscented transform of a linear map gives its
// mean and covariance exactly, so the prediction is FilterModel::predict (A x, A P A^T + Q), the
// EKF's, without sigma points.
// Measurement update: scaled unscented transform (Wan / van der Merwe) of the output model
// g(x): 2 NX + 1 sigma points chi_0 = x, chi_{+-j} = x +- gamma L_j (P = L L^T by Cholesky,
// gamma = sqrt(NX + lambda), lambda = alpha^2 (NX + kappa) - NX), each through g; then
//   y_hat = sum Wm_i Y_i,  S = sum Wc_i (Y_i - y_hat)(..)^T + R,  P_xy = sum Wc_i (chi_i - x)(Y_i - y_hat)^T,
//   K = P_xy S^-1,  x += K (y - y_hat),  P -= K S K^T (symmetrised).
// The mean and covariance of g are captured to second order (the EKF: first order), e.g. the
// mean of the centripetal term w^2 p is (w_hat^2 + var w) p. Cost: 2 NX + 1 evaluations of g per
// update instead of one g and its Jacobian.
//
// Fixed-size matrices throughout; ukf.cpp instantiates Ukf<9> and Ukf<15>. No call after
// construction allocates.
#pragma once

#include <array>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "reflex/core/filter_model.h"
#include "reflex/core/robot_config.h"

namespace reflex::core {

template <int NX>
class Ukf {
 public:
  using Model = FilterModel<NX>;
  static constexpr int kStates = NX;
  static constexpr bool kBias = Model::kBias;
  static constexpr int kNy = Model::kNy;
  static constexpr int kSigma = 2 * NX + 1;  // sigma points
  using VecX = typename Model::VecX;
  using MatX = typename Model::MatX;
  using VecY = typename Model::VecY;
  using MatY = Eigen::Matrix<double, kNy, kNy>;
  using MatXY = Eigen::Matrix<double, NX, kNy>;
  using State = FilterState<NX>;

  // mounting: (E)p_S and the Euler angles of S relative to E; g_0: gravity in world frame.
  // cfg.ukf_alpha / ukf_beta / ukf_kappa set the weights (validated by the config reader).
  Ukf(const EkfConfig& cfg, const ImuMountingConfig& mounting, const Vec3& g_0_mps2);

  // x = [x_E, xd_E, 0, (0, 0)], P = P0 (the EKF's).
  void init(const Vec3& x_E, const Vec3& xd_E, State& s) const { model_.init(x_E, xd_E, s); }
  // Exact linear prediction (see above), n_steps times.
  void predict(State& s, int n_steps = 1) const { model_.predict(s, n_steps); }
  // Sigma-point measurement update with the blocks present in m. Returns false (state unchanged)
  // if nothing was measured, a measured value or the state is not finite, P or the innovation
  // covariance is not positive definite, or the result is not finite.
  bool update(State& s, const EkfMeasurement& m) const;

  // The unscented transform of the whole output model at s: mean y_hat, covariance Pyy (without
  // R) and cross covariance Pxy. False (outputs unspecified) if P is not positive definite.
  bool output_moments(const State& s, VecY& y_hat, MatY& Pyy, MatXY& Pxy) const;

  void output(const VecX& x, VecY& y) const { model_.output(x, y); }
  double observability(const VecX& x, bool& observable) const {
    return model_.observability(x, observable);
  }
  const EkfConfig& config() const { return model_.config(); }
  const Model& model() const { return model_; }

  // Weights and spread (Wm0 + 2 NX Wi = 1; Wc0 = Wm0 + 1 - alpha^2 + beta).
  double weight_mean0() const { return wm0_; }
  double weight_cov0() const { return wc0_; }
  double weight() const { return wi_; }
  double spread() const { return gamma_; }

 private:
  // Sigma points through the output rows `rows`: Y0 = g(x), Yp/Ym the columns for x +- gamma L_j.
  template <std::size_t NYS>
  bool transform(const State& s, const std::array<int, NYS>& rows,
                 Eigen::Matrix<double, static_cast<int>(NYS), 1>& y_hat,
                 Eigen::Matrix<double, static_cast<int>(NYS), static_cast<int>(NYS)>& Pyy,
                 Eigen::Matrix<double, NX, static_cast<int>(NYS)>& Pxy) const;
  template <std::size_t NYS>
  bool update_rows(State& s, const std::array<int, NYS>& rows, const VecY& y) const;

  Model model_;
  double gamma_ = 0.0;  // sqrt(NX + lambda)
  double wm0_ = 0.0, wc0_ = 0.0, wi_ = 0.0;
};

extern template class Ukf<9>;
extern template class Ukf<15>;

}  // namespace reflex::core
