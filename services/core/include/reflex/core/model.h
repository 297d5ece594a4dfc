// Kinematics and operational-space dynamics of the planar 3-RRR robot (paper Sec. II).
//
// Conventions (all in world frame 0 unless named otherwise):
//   x_E = [x, y, phi]: platform origin and orientation.
//   Chain i has joint angles q_i = [q_i1, q_i2, q_i3]: q_i1 the active joint, measured from the
//   base frame orientation psi_i; q_i2 the elbow (link 2 relative to link 1); q_i3 the platform
//   joint (platform relative to link 2). Absolute link angles: alpha_i = psi_i + q_i1,
//   beta_i = alpha_i + q_i2, and phi = beta_i + q_i3.
//   q (9) is stacked chain-wise [q_11 q_12 q_13 q_21 ...].
//   Loop closure of chain i (paper II-A): A_i + l1 e(alpha_i) + l2 e(beta_i) = p + R(phi) c_i,
//   with c_i the coupling joint in the platform frame.
//
// Model (immutable, from a validated RobotConfig) and Workspace (per-sample results, preallocated)
// are apart: the per-sample calls never allocate.
#pragma once

#include <Eigen/LU>

#include "reflex/core/robot_config.h"

namespace reflex::core {

using VecP = Eigen::Matrix<double, kNumParams, 1>;
using Mat3P = Eigen::Matrix<double, 3, kNumParams>;

enum class FkStatus : int { kConverged = 0, kNotConverged = 1, kNearSingular = 2 };
enum class IkStatus : int { kOk = 0, kUnreachable = 1 };

struct FkOptions {
  int max_iterations = 20;    // Newton-Raphson cap, [1, 1000] (estimator config)
  double tolerance = 1e-12;   // [m^2] on the constraint residual |C_i - B_i|^2 - l2^2, (0, 1e-3]
  double singular_det = 0.02; // below this normalised |det| the solve is refused (near singular)
};

// Which body a point belongs to (for contact Jacobians and isolation).
struct BodyRef {
  enum Kind : int { kPlatform = 0, kLink1 = 1, kLink2 = 2 } kind = kPlatform;
  int chain = 0;  // 0..2, ignored for the platform
};

struct Workspace {
  Vec3 x = Vec3::Zero();   // [m, m, rad] pose the kinematics were evaluated at
  Vec3 xd = Vec3::Zero();  // [m/s, m/s, rad/s]
  Vec9 q = Vec9::Zero();   // [rad] all joint angles
  Vec9 qd = Vec9::Zero();  // [rad/s] all joint rates, J_q_x * xd
  std::array<double, kNumChains> alpha{};  // [rad] absolute link 1 angles
  std::array<double, kNumChains> beta{};   // [rad] absolute link 2 angles
  std::array<Vec2, kNumChains> B{};        // [m] elbow joints B_i
  std::array<Vec2, kNumChains> C{};        // [m] coupling joints C_i, world

  Mat93 J_q_x = Mat93::Zero();   // qd = J_q_x xd (paper II-A)
  Mat93 Jd_q_x = Mat93::Zero();  // d/dt J_q_x along xd
  Mat3 J_qa_x = Mat3::Zero();    // qd_a = J_qa_x xd, the inverse of J_x_qa
  Mat3 Jd_qa_x = Mat3::Zero();
  Eigen::PartialPivLU<Mat3> lu_J_qa_x;  // to solve with J_x_qa = J_qa_x^-1, never invert
  double det_dk = 0.0;  // normalised direct-kinematics singularity measure (|det|, 1 ideal)
  double det_ik = 0.0;  // min_i |sin q_i2| (1 ideal, 0 at a stretched or folded chain)

  // Dynamics, eq. (1), filled by Model::dynamics().
  Mat3 M_x = Mat3::Zero();     // [kg, kg m, kg m^2] inertia in operational space
  Mat3 C_x = Mat3::Zero();     // Coriolis matrix with c_x = C_x xd and Mdot_x = C_x + C_x^T
  Vec3 c_x = Vec3::Zero();     // [N, N, Nm]
  Vec3 g_x = Vec3::Zero();     // [N, N, Nm]
  Vec3 F_fr_x = Vec3::Zero();  // [N, N, Nm]
};

class Model {
 public:
  // cfg must be validated (reflex::config does); asserts internal consistency only.
  explicit Model(const RobotConfig& cfg);

  const RobotConfig& config() const { return cfg_; }
  const DynamicsConfig& dynamics_params() const { return cfg_.dynamics; }
  // Replace the dynamics parameters (identification); kinematics unchanged.
  void set_dynamics(const DynamicsConfig& d) { cfg_.dynamics = d; }

  // Closed-form inverse kinematics (paper II-A): all 9 joint angles for pose x.
  IkStatus inverse_kinematics(const Vec3& x, Vec9& q) const;

  // Forward kinematics by Newton-Raphson on the loop-closure equations, seeded with x_inout
  // (the previous solution). Returns a status; never throws. iterations_out may be null.
  FkStatus forward_kinematics(const Vec3& q_a, Vec3& x_inout, const FkOptions& opt = {},
                              int* iterations_out = nullptr) const;

  // Joint angles, Jacobians J_q_x, J_qa_x, their time derivatives and singularity measures at
  // (x, xd). Requires x reachable (IK ok); returns false otherwise.
  bool kinematics(const Vec3& x, const Vec3& xd, Workspace& ws) const;

  // M_x, C_x, c_x, g_x, F_fr_x at the state in ws (after kinematics()). Eq. (1).
  void dynamics(Workspace& ws) const;

  // F_m,x = J_x_qa^{-T} tau_m = J_qa_x^T tau_m (paper III-A).
  Vec3 motor_wrench(const Workspace& ws, const Vec3& tau_m_Nm) const {
    return ws.J_qa_x.transpose() * tau_m_Nm;
  }
  // tau_m = J_x_qa^T F (inverse of motor_wrench), by solving with the stored LU.
  Vec3 motor_torque(const Workspace& ws, const Vec3& F_x) const;

  // Operational-space regressor (after kinematics()): M_x xdd + c_x + F_fr_x = Y_x th,
  // th = DynamicsConfig::theta(). g_x is not part of it (known first moments).
  void regressor_x(const Workspace& ws, const Vec3& xdd, Mat3P& Y_x) const;
  // Joint-space regressor: tau_m - J_x_qa^T g_x = Y_tau th (identification, eq. 1 with F_ext = 0).
  void regressor_tau(const Workspace& ws, const Vec3& xdd, Mat3P& Y_tau) const;

  // Contact-point Jacobian J_{x_C,x} (eq. 2): [v_C; omega_body] = J * xd, for a point given in the
  // body's frame (link: along the link from its proximal joint, perpendicular to it; platform:
  // platform frame). F_ext,x = J^T [f_C; m_body].
  Mat3 contact_jacobian(const Workspace& ws, const BodyRef& body, const Vec2& point_body_m) const;
  // World position of that point.
  Vec2 point_world(const Workspace& ws, const BodyRef& body, const Vec2& point_body_m) const;

  // Kinetic energy 0.5 xd^T M_x xd (after dynamics()).
  static double kinetic_energy(const Workspace& ws) { return 0.5 * ws.xd.dot(ws.M_x * ws.xd); }

  // Task-space and singularity limits. Returns false and a static reason if violated.
  bool within_limits(const Workspace& ws, const char** reason = nullptr) const;

  // Platform coupling joint c_i in the platform frame.
  const Vec2& platform_joint(int i) const { return c_E_[i]; }
  // Chain i's own th1, th3 from the shared ones: identical links on link 1s of different length
  // l1_i (the bench's differ by up to 0.16 %) give th1_i = th1 + m2 (l1_i^2 - l1^2) and
  // th3_i = th3 l1_i / l1 about the mean l1; with m2 = th3 / (l1 s2) both stay linear in theta:
  // th1_i = th1 + kappa_i th3, th3_i = lambda_i th3 (s2 = com.s2_m, a length, not identified).
  double chain_kappa(int i) const { return kappa_[i]; }
  double chain_lambda(int i) const { return lambda_[i]; }

 private:
  RobotConfig cfg_;
  std::array<Vec2, kNumChains> c_E_{};
  std::array<double, kNumChains> kappa_{}, lambda_{};  // see chain_kappa
};

}  // namespace reflex::core
