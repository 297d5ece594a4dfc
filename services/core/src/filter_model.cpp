// State-space model of the platform filters (paper Sec. III-B, eqs. 6-9). See filter_model.h.
#include "reflex/core/filter_model.h"

#include <cmath>

#include <Eigen/QR>
#include <Eigen/SVD>

#include "reflex/core/imu_model.h"

namespace reflex::core {

namespace ix = ekf_index;
namespace iy = ekf_output;

const char* filter_kind_name(FilterKind k) { return k == FilterKind::kUkf ? "ukf" : "ekf"; }

bool parse_filter_kind(const std::string& name, FilterKind& out) {
  if (name == "ekf") out = FilterKind::kEkf;
  else if (name == "ukf") out = FilterKind::kUkf;
  else return false;
  return true;
}

template <int NX>
FilterModel<NX>::FilterModel(const EkfConfig& cfg, const ImuMountingConfig& mounting,
                             const Vec3& g_0_mps2)
    : cfg_(cfg), p_S_E_m_(mounting.position_m), g_0_mps2_(g_0_mps2) {
  // Constant-acceleration transition, eq. (6); biases are random walks (identity).
  const double T = cfg.sample_time_s;
  A_.setIdentity();
  A_.template block<3, 3>(ix::kPose, ix::kVel) = T * Mat3::Identity();
  A_.template block<3, 3>(ix::kPose, ix::kAcc) = 0.5 * T * T * Mat3::Identity();
  A_.template block<3, 3>(ix::kVel, ix::kAcc) = T * Mat3::Identity();

  VecX q = VecX::Zero(), p0 = VecX::Constant(cfg.p0);
  q.template segment<3>(ix::kPose) = cfg.q_pose;
  q.template segment<3>(ix::kVel) = cfg.q_vel;
  q.template segment<3>(ix::kAcc) = cfg.q_acc;
  if constexpr (kBias) {
    q.template segment<3>(ix::kBiasAcc).setConstant(cfg.q_bias_acc);
    q.template segment<3>(ix::kBiasGyro).setConstant(cfg.q_bias_gyro);
    p0.template segment<3>(ix::kBiasAcc).setConstant(cfg.p0_bias_acc);
    p0.template segment<3>(ix::kBiasGyro).setConstant(cfg.p0_bias_gyro);
  }
  Q_ = q.asDiagonal();
  P0_ = p0.asDiagonal();
  R_.template segment<3>(iy::kPose) = cfg.r_pose;
  R_.template segment<3>(iy::kGyro) = cfg.r_gyro;
  R_.template segment<3>(iy::kAcc) = cfg.r_acc;
  const Vec3 e = mounting.euler_xyz_deg * kDegToRad;
  R_S_E_ = rotation_xyz_intrinsic<double>(e[0], e[1], e[2]).transpose();
}

template <int NX>
void FilterModel<NX>::init(const Vec3& x_E, const Vec3& xd_E, State& s) const {
  s.x.setZero();
  s.x.template segment<3>(ix::kPose) = x_E;
  s.x.template segment<3>(ix::kVel) = xd_E;
  s.P = P0_;
}

template <int NX>
void FilterModel<NX>::predict(State& s, int n_steps) const {
  // f is linear, so A_k = A (lines 1-2). A P A^T + Q (line 3) by block row/column operations
  // that apply A's I / T I / T^2/2 I blocks: O(NX^2) instead of two dense NX^3 products.
  // (test_ekf checks this against the dense product.)
  const double T = cfg_.sample_time_s, T2 = 0.5 * T * T;
  for (int k = 0; k < n_steps; ++k) {
    s.x.template segment<3>(ix::kPose) +=
        T * s.x.template segment<3>(ix::kVel) + T2 * s.x.template segment<3>(ix::kAcc);
    s.x.template segment<3>(ix::kVel) += T * s.x.template segment<3>(ix::kAcc);
    // Rows: P <- A P.
    s.P.template middleRows<3>(ix::kPose) +=
        T * s.P.template middleRows<3>(ix::kVel) + T2 * s.P.template middleRows<3>(ix::kAcc);
    s.P.template middleRows<3>(ix::kVel) += T * s.P.template middleRows<3>(ix::kAcc);
    // Columns: P <- P A^T.
    s.P.template middleCols<3>(ix::kPose) +=
        T * s.P.template middleCols<3>(ix::kVel) + T2 * s.P.template middleCols<3>(ix::kAcc);
    s.P.template middleCols<3>(ix::kVel) += T * s.P.template middleCols<3>(ix::kAcc);
    s.P += Q_;
  }
}

template <int NX>
void FilterModel<NX>::output(const VecX& x, VecY& y) const {
  Vec3 omega_S, f_S;
  imu_output_rotated<double>(x.template segment<3>(ix::kPose), x.template segment<3>(ix::kVel),
                             x.template segment<3>(ix::kAcc), p_S_E_m_, R_S_E_, g_0_mps2_,
                             omega_S, f_S);
  y.template segment<3>(iy::kPose) = x.template segment<3>(ix::kPose);
  y.template segment<3>(iy::kGyro) = omega_S;
  y.template segment<3>(iy::kAcc) = f_S;
  if constexpr (kBias) {
    y.template segment<3>(iy::kGyro) += x.template segment<3>(ix::kBiasGyro);
    y.template segment<3>(iy::kAcc) += x.template segment<3>(ix::kBiasAcc);
  }
}

template <int NX>
void FilterModel<NX>::output_jacobian(const VecX& x, MatYX& C) const {
  // Derivatives of eqs. (8)-(9) as written in imu_model.h:
  //   a_E = E_R_0 (a_0 - g_0) + wd e_z x p + w^2 (-p_xy),  f_S = S_R_E a_E,  omega_S = S_R_E e_z w
  C.setZero();
  C.template block<3, 3>(iy::kPose, ix::kPose).setIdentity();
  const double phi = x[ix::kPose + kPhi];
  const double w = x[ix::kVel + kPhi];
  const double c = std::cos(phi), s = std::sin(phi);
  const double ax0 = x[ix::kAcc + kX] - g_0_mps2_[0];
  const double ay0 = x[ix::kAcc + kY] - g_0_mps2_[1];
  const double px = p_S_E_m_[0], py = p_S_E_m_[1];

  // Gyro: d omega_S / d phid = S_R_E e_z.
  C.template block<3, 1>(iy::kGyro, ix::kVel + kPhi) = R_S_E_.col(2);

  // Accelerometer, derivatives of a_E (third row constant), then rotated into S.
  const Vec3 da_dphi(-s * ax0 + c * ay0, -c * ax0 - s * ay0, 0.0);
  const Vec3 da_dxdd(c, -s, 0.0);
  const Vec3 da_dydd(s, c, 0.0);
  const Vec3 da_dw(-2.0 * w * px, -2.0 * w * py, 0.0);
  const Vec3 da_dwd(-py, px, 0.0);
  C.template block<3, 1>(iy::kAcc, ix::kPose + kPhi) = R_S_E_ * da_dphi;
  C.template block<3, 1>(iy::kAcc, ix::kVel + kPhi) = R_S_E_ * da_dw;
  C.template block<3, 1>(iy::kAcc, ix::kAcc + kX) = R_S_E_ * da_dxdd;
  C.template block<3, 1>(iy::kAcc, ix::kAcc + kY) = R_S_E_ * da_dydd;
  C.template block<3, 1>(iy::kAcc, ix::kAcc + kPhi) = R_S_E_ * da_dwd;

  if constexpr (kBias) {
    C.template block<3, 3>(iy::kGyro, ix::kBiasGyro).setIdentity();
    C.template block<3, 3>(iy::kAcc, ix::kBiasAcc).setIdentity();
  }
}

template <int NX>
double FilterModel<NX>::observability(const VecX& x, bool& observable) const {
  // O = [M; M A; ...; M A^(NX-1)] with M = R^-1/2 C (outputs in units of their noise) and the
  // states scaled to one sample period (x, T xd, T^2 xdd, T^2 b_acc, T b_gyro: all in output
  // units), so the singular values compare like with like. Returned: sigma_min / sigma_max.
  // The SVD works on O itself; the Gram matrix O^T O would square the condition number.
  const double T = cfg_.sample_time_s;
  VecX scale = VecX::Ones();
  scale.template segment<3>(ix::kVel).setConstant(1.0 / T);
  scale.template segment<3>(ix::kAcc).setConstant(1.0 / (T * T));
  if constexpr (kBias) {
    scale.template segment<3>(ix::kBiasAcc).setConstant(1.0 / (T * T));
    scale.template segment<3>(ix::kBiasGyro).setConstant(1.0 / T);
  }
  MatYX M;
  output_jacobian(x, M);
  for (int i = 0; i < kNy; ++i) M.row(i) /= std::sqrt(R_[i]);
  Eigen::Matrix<double, kNy * NX, NX> O;
  for (int i = 0; i < NX; ++i) {
    O.template block<kNy, NX>(kNy * i, 0) = M * scale.asDiagonal();
    M = (M * A_).eval();
  }
  // Householder QR first (O = Q R, same singular values as the square R), then an SVD of R.
  const Eigen::HouseholderQR<Eigen::Matrix<double, kNy * NX, NX>> qr(O);
  const MatX Rq = qr.matrixQR().template topRows<NX>().template triangularView<Eigen::Upper>();
  const Eigen::JacobiSVD<MatX> svd(Rq);
  const auto& sv = svd.singularValues();
  const double ratio = sv[0] > 0.0 ? sv[NX - 1] / sv[0] : 0.0;
  observable = ratio > cfg_.observability_tol;
  return ratio;
}

template class FilterModel<9>;
template class FilterModel<15>;

}  // namespace reflex::core
