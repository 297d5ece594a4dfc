// EKF of paper Sec. III-B (Algorithm 1). See ekf.h; the model is filter_model.cpp's.
#include "reflex/core/ekf.h"

namespace reflex::core {

template <int NX>
template <std::size_t NYS>
bool Ekf<NX>::update_rows(State& s, const std::array<int, NYS>& rows, const VecY& y) const {
  constexpr int N = static_cast<int>(NYS);
  VecY y_pred;
  MatYX C_full;
  model_.output(s.x, y_pred);          // line 4
  model_.output_jacobian(s.x, C_full); // line 5
  const VecY& R = model_.measurement_noise();
  Eigen::Matrix<double, N, NX> C;
  Eigen::Matrix<double, N, 1> innov, r;
  for (int i = 0; i < N; ++i) {
    C.row(i) = C_full.row(rows[i]);
    innov[i] = y[rows[i]] - y_pred[rows[i]];
    r[i] = R[rows[i]];
  }
  const Eigen::Matrix<double, N, NX> CP = C * s.P;
  Eigen::Matrix<double, N, N> S = CP * C.transpose();
  S.diagonal() += r;
  // Line 6 without the inverse: K^T = S^-1 (C P), S symmetric positive definite -> Cholesky.
  const Eigen::LLT<Eigen::Matrix<double, N, N>> llt(S);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix<double, NX, N> K = llt.solve(CP).transpose();
  if (!K.allFinite()) return false;
  s.x += K * innov;  // line 8
  if (model_.config().joseph_form) {
    // P = (I - K C) P (I - K C)^T + K R K^T: positive semi-definite for any gain. Evaluated as
    // M = (I - K C) P = P - K (C P), then M (I - K C)^T = M - (M C^T) K^T: the same products
    // with the NY-wide factors instead of two dense NX x NX x NX ones.
    const MatX Mkc = s.P - K * CP;
    const Eigen::Matrix<double, NX, N> MCt = Mkc * C.transpose();
    s.P = Mkc - MCt * K.transpose() + K * r.asDiagonal() * K.transpose();
  } else {
    s.P -= K * CP;  // line 7
  }
  s.P = 0.5 * (s.P + s.P.transpose()).eval();
  return true;
}

template <int NX>
bool Ekf<NX>::update(State& s, const EkfMeasurement& m) const {
  return with_measured_rows(m, [&](const auto& rows, const VecY& y) { return update_rows(s, rows, y); });
}

template class Ekf<9>;
template class Ekf<15>;

}  // namespace reflex::core
