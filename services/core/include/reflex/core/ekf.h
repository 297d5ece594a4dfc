// Extended Kalman filter fusing the forward-kinematics pose with one platform IMU
// (paper Sec. III-B, eqs. 6-9, Algorithm 1; parameters of Sec. IV-B, eq. 11).
//
// State (NX = 9, the paper):  [x_E (3), xd_E (3), xdd_E (3)]           in world frame 0
//       (NX = 15, beyond it): [..., b_acc_S (3), b_gyro_S (3)]          IMU biases, sensor frame S
// Output (up to 9 rows):      [x_E (3), (S)omega (3), (S)a_S (3)]        eq. (7)
//
// The model (transition, output, Jacobian, observability) is filter_model.h's; this class adds
// the EKF's measurement update. The state dimension is a template parameter so every matrix
// stays fixed-size; ekf.cpp instantiates Ekf<9> and Ekf<15>. No call after construction
// allocates.
#pragma once

#include <array>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "reflex/core/filter_model.h"
#include "reflex/core/robot_config.h"

namespace reflex::core {

template <int NX>
class Ekf {
 public:
  using Model = FilterModel<NX>;
  static constexpr int kStates = NX;
  static constexpr bool kBias = Model::kBias;
  static constexpr int kNy = Model::kNy;
  using VecX = typename Model::VecX;
  using MatX = typename Model::MatX;
  using VecY = typename Model::VecY;
  using MatYX = typename Model::MatYX;
  using State = FilterState<NX>;

  // mounting: (E)p_S and the Euler angles of S relative to E; g_0: gravity in world frame.
  Ekf(const EkfConfig& cfg, const ImuMountingConfig& mounting, const Vec3& g_0_mps2)
      : model_(cfg, mounting, g_0_mps2) {}

  // x = [x_E, xd_E, 0, (0, 0)], P = P0.
  void init(const Vec3& x_E, const Vec3& xd_E, State& s) const { model_.init(x_E, xd_E, s); }
  // Process update (Algorithm 1 lines 1-3), n_steps times (n_steps > 1 predicts through a gap).
  void predict(State& s, int n_steps = 1) const { model_.predict(s, n_steps); }
  // Measurement update (lines 4-8) with the blocks present in m. Returns false (state unchanged)
  // if the innovation covariance is not positive definite or nothing was measured.
  bool update(State& s, const EkfMeasurement& m) const;

  // Output model g(x), eq. (7), with the biases added when NX = 15.
  void output(const VecX& x, VecY& y) const { model_.output(x, y); }
  // Analytic output Jacobian C = dg/dx (line 5).
  void output_jacobian(const VecX& x, MatYX& C) const { model_.output_jacobian(x, C); }
  const MatX& transition() const { return model_.transition(); }
  const MatX& process_noise() const { return model_.process_noise(); }
  const VecY& measurement_noise() const { return model_.measurement_noise(); }

  // Kalman rank criterion of (A, C(x)) (paper III-B), see FilterModel::observability.
  double observability(const VecX& x, bool& observable) const {
    return model_.observability(x, observable);
  }

  const EkfConfig& config() const { return model_.config(); }
  const Model& model() const { return model_; }

 private:
  template <std::size_t NYS>
  bool update_rows(State& s, const std::array<int, NYS>& rows, const VecY& y) const;

  Model model_;
};

extern template class Ekf<9>;
extern template class Ekf<15>;

}  // namespace reflex::core
