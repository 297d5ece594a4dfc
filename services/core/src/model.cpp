// Kinematics and operational-space dynamics of the planar 3-RRR robot (paper Sec. II).
#include "reflex/core/model.h"

#include <cassert>
#include <cmath>

namespace reflex::core {
namespace {

constexpr double kPi = 3.14159265358979323846;

inline Vec2 e(double t) { return Vec2(std::cos(t), std::sin(t)); }
inline Vec2 e_perp(double t) { return Vec2(-std::sin(t), std::cos(t)); }
inline Vec2 rot(double t, const Vec2& v) {
  const double c = std::cos(t), s = std::sin(t);
  return Vec2(c * v.x() - s * v.y(), s * v.x() + c * v.y());
}
// E v: rotation by +90 deg (d/dt of R(t) v is E R(t) v tdot).
inline Vec2 perp(const Vec2& v) { return Vec2(-v.y(), v.x()); }
inline double cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }
inline double wrap(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a < 0) a += 2.0 * kPi;
  return a - kPi;
}

// G_i = d C_i / d x = [I2, E R(phi) c_i].
inline Mat23 coupling_jacobian(const Vec2& Rc) {
  Mat23 G;
  G << 1.0, 0.0, -Rc.y(), 0.0, 1.0, Rc.x();
  return G;
}

}  // namespace

Model::Model(const RobotConfig& cfg) : cfg_(cfg) {
  const double l1 = cfg_.mean_l1_m();
  const double s2 = cfg_.com.s2_m;
  for (int i = 0; i < kNumChains; ++i) {
    c_E_[i] = cfg_.platform.joint_radius_m * e(cfg_.platform.joint_angles_rad[i]);
    const double li = cfg_.chains[i].l1_m;
    lambda_[i] = li / l1;
    kappa_[i] = s2 > 0.0 ? (li * li - l1 * l1) / (l1 * s2) : 0.0;
  }
}

IkStatus Model::inverse_kinematics(const Vec3& x, Vec9& q) const {
  const Vec2 p(x[kX], x[kY]);
  for (int i = 0; i < kNumChains; ++i) {
    const ChainConfig& ch = cfg_.chains[i];
    const Vec2 C = p + rot(x[kPhi], c_E_[i]);
    const Vec2 d = C - ch.base_m;
    const double D = d.norm();
    if (!(D < ch.l1_m + ch.l2_m) || !(D > std::abs(ch.l1_m - ch.l2_m))) return IkStatus::kUnreachable;
    const double cg = (ch.l1_m * ch.l1_m + D * D - ch.l2_m * ch.l2_m) / (2.0 * ch.l1_m * D);
    const double gamma = std::acos(std::min(1.0, std::max(-1.0, cg)));
    // Link 1 turned clockwise from A->C by gamma gives a CCW elbow (sin q2 > 0) for elbow = +1.
    const double alpha = std::atan2(d.y(), d.x()) - ch.elbow * gamma;
    const Vec2 B = ch.base_m + ch.l1_m * e(alpha);
    const Vec2 bc = C - B;
    const double beta = std::atan2(bc.y(), bc.x());
    q[3 * i + 0] = wrap(alpha - ch.base_angle_rad);
    q[3 * i + 1] = wrap(beta - alpha);
    q[3 * i + 2] = wrap(x[kPhi] - beta);
  }
  return IkStatus::kOk;
}

FkStatus Model::forward_kinematics(const Vec3& q_a, Vec3& x_inout, const FkOptions& opt,
                                   int* iterations_out) const {
  // Unknown x; per chain the distance constraint |C_i(x) - B_i(q_a)|^2 - l2^2 = 0 (loop closure
  // with the passive angles eliminated). Newton-Raphson from the previous solution.
  std::array<Vec2, kNumChains> B;
  for (int i = 0; i < kNumChains; ++i) {
    const ChainConfig& ch = cfg_.chains[i];
    B[i] = ch.base_m + ch.l1_m * e(ch.base_angle_rad + q_a[i]);
  }
  Vec3 x = x_inout;
  Vec3 r;
  Mat3 J;
  int it = 0;
  bool converged = false;
  double det_n = 0.0;
  for (; it <= opt.max_iterations; ++it) {
    Mat3 N;  // rows normalised: singularity measure of the direct kinematics
    for (int i = 0; i < kNumChains; ++i) {
      const Vec2 Rc = rot(x[kPhi], c_E_[i]);
      const Vec2 u = Vec2(x[kX], x[kY]) + Rc - B[i];
      r[i] = u.squaredNorm() - cfg_.chains[i].l2_m * cfg_.chains[i].l2_m;
      J.row(i) = 2.0 * u.transpose() * coupling_jacobian(Rc);
      const double un = u.norm();
      N.row(i) << u.x() / un, u.y() / un, cross(Rc, u) / (un * cfg_.platform.joint_radius_m);
    }
    det_n = std::abs(N.determinant());
    if (r.cwiseAbs().maxCoeff() < opt.tolerance) {
      converged = true;
      break;
    }
    if (it == opt.max_iterations) break;
    if (det_n < opt.singular_det) break;
    const Eigen::PartialPivLU<Mat3> lu(J);
    x -= lu.solve(r);
    if (!x.allFinite()) break;
  }
  if (iterations_out) *iterations_out = it;
  if (det_n < opt.singular_det) return FkStatus::kNearSingular;
  if (!converged) return FkStatus::kNotConverged;
  x_inout = x;
  return FkStatus::kConverged;
}

bool Model::kinematics(const Vec3& x, const Vec3& xd, Workspace& ws) const {
  if (inverse_kinematics(x, ws.q) != IkStatus::kOk) return false;
  ws.x = x;
  ws.xd = xd;
  const Vec2 p(x[kX], x[kY]);
  Mat3 N;
  double det_ik = 1.0;
  for (int i = 0; i < kNumChains; ++i) {
    const ChainConfig& ch = cfg_.chains[i];
    const double alpha = ch.base_angle_rad + ws.q[3 * i];
    const double beta = alpha + ws.q[3 * i + 1];
    ws.alpha[i] = alpha;
    ws.beta[i] = beta;
    const Vec2 Rc = rot(x[kPhi], c_E_[i]);
    ws.B[i] = ch.base_m + ch.l1_m * e(alpha);
    ws.C[i] = p + Rc;
    const Mat23 G = coupling_jacobian(Rc);
    // Velocity loop closure: l1 e_perp(alpha) alphad + l2 e_perp(beta) betad = G xd. Solved in
    // closed form by projecting on e(beta) and e(alpha) (the 2x2 system's Cramer solution).
    const double s_ba = std::sin(beta - alpha);  // = sin q_i2
    const Eigen::Matrix<double, 1, 3> J_alpha = e(beta).transpose() * G / (ch.l1_m * s_ba);
    const Eigen::Matrix<double, 1, 3> J_beta = e(alpha).transpose() * G / (-ch.l2_m * s_ba);
    const double ad = J_alpha.dot(xd), bd = J_beta.dot(xd);
    // Time derivative: A Jdot = Gdot - Adot J with Adot = [-l1 e(alpha) alphad, -l2 e(beta) betad]
    // and Gdot = [0, 0, -R(phi) c_i phid].
    Mat23 rhs = Mat23::Zero();
    rhs.col(2) = -Rc * xd[kPhi];
    rhs += ch.l1_m * ad * e(alpha) * J_alpha + ch.l2_m * bd * e(beta) * J_beta;
    const Eigen::Matrix<double, 1, 3> Jd_alpha = e(beta).transpose() * rhs / (ch.l1_m * s_ba);
    const Eigen::Matrix<double, 1, 3> Jd_beta = e(alpha).transpose() * rhs / (-ch.l2_m * s_ba);

    const Eigen::Matrix<double, 1, 3> e_phi(0.0, 0.0, 1.0);
    ws.J_q_x.row(3 * i + 0) = J_alpha;
    ws.J_q_x.row(3 * i + 1) = J_beta - J_alpha;
    ws.J_q_x.row(3 * i + 2) = e_phi - J_beta;
    ws.Jd_q_x.row(3 * i + 0) = Jd_alpha;
    ws.Jd_q_x.row(3 * i + 1) = Jd_beta - Jd_alpha;
    ws.Jd_q_x.row(3 * i + 2) = -Jd_beta;
    ws.J_qa_x.row(i) = J_alpha;
    ws.Jd_qa_x.row(i) = Jd_alpha;

    const Vec2 u = e(beta);
    N.row(i) << u.x(), u.y(), cross(Rc, u) / cfg_.platform.joint_radius_m;
    det_ik = std::min(det_ik, std::abs(s_ba));
  }
  ws.qd = ws.J_q_x * xd;
  ws.lu_J_qa_x.compute(ws.J_qa_x);
  ws.det_dk = std::abs(N.determinant());
  ws.det_ik = det_ik;
  return true;
}

void Model::dynamics(Workspace& ws) const {
  const DynamicsConfig& d = cfg_.dynamics;
  const double th1 = d.inertial[0], th2 = d.inertial[1], th3 = d.inertial[2];
  const double th4 = d.inertial[3], th5 = d.inertial[4];
  const Vec2 g(d.gravity_mps2.x(), d.gravity_mps2.y());
  const double eps = d.coulomb_smoothing_radps;

  ws.M_x.setZero();
  ws.C_x.setZero();
  ws.g_x.setZero();
  ws.F_fr_x.setZero();
  for (int i = 0; i < kNumChains; ++i) {
    // Subsystem of chain i in its relative coordinates (q_i1, q_i2): a planar two-link arm.
    const Mat23 J = ws.J_q_x.middleRows<2>(3 * i);
    const Mat23 Jd = ws.Jd_q_x.middleRows<2>(3 * i);
    const double q2 = ws.q[3 * i + 1];
    const double qd1 = ws.qd[3 * i], qd2 = ws.qd[3 * i + 1];
    const double c2 = std::cos(q2), s2 = std::sin(q2);
    const double th1i = th1 + kappa_[i] * th3, th3i = lambda_[i] * th3;  // chain_kappa
    Mat2 M;
    M << th1i + 2.0 * th3i * c2, th2 + th3i * c2, th2 + th3i * c2, th2;
    const double h = -th3i * s2;
    Mat2 C;  // Christoffel form: Mdot - 2C skew-symmetric
    C << h * qd2, h * (qd1 + qd2), -h * qd1, 0.0;
    ws.M_x.noalias() += J.transpose() * M * J;
    ws.C_x.noalias() += J.transpose() * (M * Jd + C * J);

    // In-plane gravity through the links' first moments (zero for the horizontal bench).
    const double dU_dalpha = -d.first_moment_link1_kgm * g.dot(e_perp(ws.alpha[i]));
    const double dU_dbeta = -d.first_moment_link2_kgm * g.dot(e_perp(ws.beta[i]));
    const Eigen::Matrix<double, 1, 3> J_alpha = ws.J_q_x.row(3 * i);
    const Eigen::Matrix<double, 1, 3> J_beta = J_alpha + ws.J_q_x.row(3 * i + 1);
    ws.g_x.noalias() += J_alpha.transpose() * dU_dalpha + J_beta.transpose() * dU_dbeta;

    // Viscous + Coulomb at the active and the first passive joint, by virtual work.
    const ChainFriction& f = d.friction[i];
    const double tau1 = f.viscous_active_Nms * qd1 + f.coulomb_active_Nm * std::tanh(qd1 / eps);
    const double tau2 = f.viscous_passive_Nms * qd2 + f.coulomb_passive_Nm * std::tanh(qd2 / eps);
    ws.F_fr_x.noalias() += J.transpose() * Vec2(tau1, tau2);
  }
  ws.M_x(0, 0) += th4;
  ws.M_x(1, 1) += th4;
  ws.M_x(2, 2) += th5;
  ws.g_x[kX] -= th4 * g.x();
  ws.g_x[kY] -= th4 * g.y();
  ws.c_x.noalias() = ws.C_x * ws.xd;
}

Vec3 Model::motor_torque(const Workspace& ws, const Vec3& F_x) const {
  // tau = J_x_qa^T F = J_qa_x^{-T} F.
  return ws.lu_J_qa_x.transpose().solve(F_x);
}

void Model::regressor_x(const Workspace& ws, const Vec3& xdd, Mat3P& Y) const {
  const double eps = cfg_.dynamics.coulomb_smoothing_radps;
  Y.setZero();
  for (int i = 0; i < kNumChains; ++i) {
    const Mat23 J = ws.J_q_x.middleRows<2>(3 * i);
    const Vec2 qdd = J * xdd + ws.Jd_q_x.middleRows<2>(3 * i) * ws.xd;
    const double q2 = ws.q[3 * i + 1];
    const double qd1 = ws.qd[3 * i], qd2 = ws.qd[3 * i + 1];
    const double c2 = std::cos(q2), s2 = std::sin(q2);
    // Chain torques M_i qdd + C_i qd, linear in th1..th3.
    const Vec2 t1(qdd[0], 0.0);
    const Vec2 t2(qdd[1], qdd[0] + qdd[1]);
    const Vec2 t3(2.0 * c2 * qdd[0] + c2 * qdd[1] - s2 * (2.0 * qd1 * qd2 + qd2 * qd2),
                  c2 * qdd[0] + s2 * qd1 * qd1);
    // th1_i t1 + th3_i t3 = th1 t1 + th3 (kappa_i t1 + lambda_i t3) (chain_kappa).
    Y.col(0).noalias() += J.transpose() * t1;
    Y.col(1).noalias() += J.transpose() * t2;
    Y.col(2).noalias() += J.transpose() * (kappa_[i] * t1 + lambda_[i] * t3);
    const int o = kNumInertial + kNumFrictionPerChain * i;
    Y.col(o + 0) = J.row(0).transpose() * qd1;
    Y.col(o + 1) = J.row(1).transpose() * qd2;
    Y.col(o + 2) = J.row(0).transpose() * std::tanh(qd1 / eps);
    Y.col(o + 3) = J.row(1).transpose() * std::tanh(qd2 / eps);
  }
  Y(kX, 3) = xdd[kX];
  Y(kY, 3) = xdd[kY];
  Y(kPhi, 4) = xdd[kPhi];
}

void Model::regressor_tau(const Workspace& ws, const Vec3& xdd, Mat3P& Y_tau) const {
  Mat3P Y_x;
  regressor_x(ws, xdd, Y_x);
  Y_tau.noalias() = ws.lu_J_qa_x.transpose().solve(Y_x);
}

Vec2 Model::point_world(const Workspace& ws, const BodyRef& b, const Vec2& p) const {
  switch (b.kind) {
    case BodyRef::kLink1:
      return cfg_.chains[b.chain].base_m + rot(ws.alpha[b.chain], p);
    case BodyRef::kLink2:
      return ws.B[b.chain] + rot(ws.beta[b.chain], p);
    case BodyRef::kPlatform:
    default:
      return Vec2(ws.x[kX], ws.x[kY]) + rot(ws.x[kPhi], p);
  }
}

Mat3 Model::contact_jacobian(const Workspace& ws, const BodyRef& b, const Vec2& p) const {
  // [v_P; omega_body] = J xd for a point fixed on the body (eq. 2 uses J^T).
  Mat3 J = Mat3::Zero();
  const Eigen::Matrix<double, 1, 3> e_phi(0.0, 0.0, 1.0);
  switch (b.kind) {
    case BodyRef::kLink1: {
      const Eigen::Matrix<double, 1, 3> J_alpha = ws.J_q_x.row(3 * b.chain);
      J.topRows<2>() = perp(rot(ws.alpha[b.chain], p)) * J_alpha;
      J.row(2) = J_alpha;
      break;
    }
    case BodyRef::kLink2: {
      const ChainConfig& ch = cfg_.chains[b.chain];
      const Eigen::Matrix<double, 1, 3> J_alpha = ws.J_q_x.row(3 * b.chain);
      const Eigen::Matrix<double, 1, 3> J_beta = J_alpha + ws.J_q_x.row(3 * b.chain + 1);
      J.topRows<2>() = ch.l1_m * e_perp(ws.alpha[b.chain]) * J_alpha +
                       perp(rot(ws.beta[b.chain], p)) * J_beta;
      J.row(2) = J_beta;
      break;
    }
    case BodyRef::kPlatform:
    default: {
      J.topRows<2>() = coupling_jacobian(rot(ws.x[kPhi], p));
      J.row(2) = e_phi;
      break;
    }
  }
  return J;
}

bool Model::within_limits(const Workspace& ws, const char** reason) const {
  const LimitsConfig& L = cfg_.limits;
  const char* why = nullptr;
  if (std::hypot(ws.x[kX], ws.x[kY]) > L.max_radius_m) why = "outside task-space radius";
  else if (std::abs(ws.x[kPhi]) > L.max_phi_rad) why = "platform angle outside limits";
  else if (ws.det_dk < L.min_det_dk) why = "near a direct-kinematics (platform) singularity";
  else if (ws.det_ik < L.min_det_ik) why = "near an inverse-kinematics (chain) singularity";
  else {
    for (int i = 0; i < kNumChains; ++i) {
      const double qa = ws.q[3 * i];
      if (qa < L.q_a_min_rad || qa > L.q_a_max_rad) {
        why = "active joint outside its range";
        break;
      }
    }
  }
  if (reason) *reason = why;
  return why == nullptr;
}

}  // namespace reflex::core
