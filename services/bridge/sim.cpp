#include "sim.h"

#include <mujoco/mujoco.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iomanip>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "reflex/core/imu_model.h"

namespace reflex::bridge {

using core::kNumChains;

namespace {

Vec2 e(double t) { return Vec2(std::cos(t), std::sin(t)); }
Vec2 perp(const Vec2& v) { return Vec2(-v.y(), v.x()); }
Vec2 rot(double t, const Vec2& v) {
  const double c = std::cos(t), s = std::sin(t);
  return Vec2(c * v.x() - s * v.y(), s * v.x() + c * v.y());
}

struct Fmt {
  std::ostringstream os;
  Fmt() { os << std::setprecision(17); }
};

std::string quat_z(double t) {
  std::ostringstream os;
  os << std::setprecision(17) << std::cos(0.5 * t) << " 0 0 " << std::sin(0.5 * t);
  return os.str();
}

}  // namespace

double contact_normal_force(const ObstacleConfig& o, double pen_m, double pen_rate_mps) {
  if (!(pen_m > 0.0)) return 0.0;
  if (o.contact_law == "hunt_crossley") {
    // Hunt & Crossley (1975): f = k_n pen^n (1 + 3/2 alpha pen_rate); k_n from the secant
    // stiffness at the reference penetration.
    const double k_n = o.stiffness_N_per_m * std::pow(kHcReferencePenetration_m, 1.0 - o.hc_exponent);
    const double f = k_n * std::pow(pen_m, o.hc_exponent) * (1.0 + 1.5 * o.hc_alpha_s_per_m * pen_rate_mps);
    return std::max(0.0, f);
  }
  return std::max(0.0, o.stiffness_N_per_m * pen_m + o.damping_Ns_per_m * pen_rate_mps);
}

Vec2 clearance_force(const ClearanceConfig& c, const Vec2& r, const Vec2& v) {
  const double rho = r.norm(), play = 1e-3 * c.elbow_play_mm;
  if (!(rho > play) || rho == 0.0) return Vec2::Zero();
  const Vec2 n = r / rho;
  const double fn = c.stiffness_N_per_m * (rho - play) + c.damping_Ns_per_m * v.dot(n);
  return fn > 0.0 ? Vec2(-fn * n) : Vec2::Zero();
}

const char* body_name(int b) {
  static const char* names[kNumBodies] = {"platform",     "chain1_link1", "chain1_link2",
                                          "chain2_link1", "chain2_link2", "chain3_link1",
                                          "chain3_link2"};
  return (b >= 0 && b < kNumBodies) ? names[b] : "unknown";
}

core::BodyRef body_ref(int b) {
  core::BodyRef r;
  if (b == 0) return r;
  r.chain = (b - 1) / 2;
  r.kind = ((b - 1) % 2 == 0) ? core::BodyRef::kLink1 : core::BodyRef::kLink2;
  return r;
}

std::string make_mjcf(const core::RobotConfig& robot, const SimConfig& sim,
                      const ObstacleConfig& obstacle, const Vec3& x_ref, double sample_period_s) {
  core::Model model(robot);
  core::Vec9 q;
  if (model.inverse_kinematics(x_ref, q) != core::IkStatus::kOk)
    throw std::runtime_error("make_mjcf: reference pose unreachable");
  const core::MassConfig& M = robot.mass;
  const core::ComConfig& com = robot.com;
  const SimImuConfig& imu = sim.imu;
  const double dt = sample_period_s / sim.substeps;
  std::ostringstream x;
  x << std::setprecision(17);
  x << "<mujoco model=\"" << robot.name << "\">\n"
    << "  <compiler angle=\"radian\" inertiafromgeom=\"false\"/>\n"
    << "  <option timestep=\"" << dt << "\" integrator=\"" << (sim.integrator == "rk4" ? "RK4" : "Euler") << "\" solver=\"Newton\" iterations=\"30\""
    << " tolerance=\"1e-10\" gravity=\"" << robot.dynamics.gravity_mps2[0] << " "
    << robot.dynamics.gravity_mps2[1] << " " << robot.dynamics.gravity_mps2[2] << "\">\n"
    << "    <flag refsafe=\"disable\" contact=\"disable\"/>\n"
    << "  </option>\n"
    << "  <default>\n"
    << "    <geom contype=\"0\" conaffinity=\"0\" rgba=\"0.7 0.7 0.75 1\"/>\n"
    << "    <joint type=\"hinge\" axis=\"0 0 1\" solreffriction=\"" << sim.friction_timeconst_s
    << " 1\"/>\n"
    << "  </default>\n"
    << "  <worldbody>\n";
  if (obstacle.enabled)
    x << "    <geom name=\"obstacle\" type=\"cylinder\" pos=\"" << obstacle.position_m[0] << " "
      << obstacle.position_m[1] << " 0\" size=\"" << obstacle.radius_m
      << " 0.1\" rgba=\"1 0.5 0 1\"/>\n";
  for (int i = 0; i < kNumChains; ++i) {
    const core::ChainConfig& ch = robot.chains[i];
    const core::ChainFriction& f = robot.dynamics.friction[i];
    const double q1 = q[3 * i], q2 = q[3 * i + 1], q3 = q[3 * i + 2];
    const bool fl = sim.coulomb_model == "frictionloss";
    const int n = i + 1;
    // Compliant drive train: a rotor body (hinge m<n>, the motor angle, actuated) carries link 1
    // on a deflection hinge q<n>1 (ref 0), so the link's angle is m<n> + q<n>1. Rigid: link 1
    // hangs on its hinge q<n>1 = the joint angle directly, the rotor lumped into I1.
    const bool compliant = sim.drive.stiffness_Nm_per_rad > 0.0;
    const double J_m = compliant ? sim.drive.rotor_inertia_kgm2 : 0.0;
    if (compliant)
      x << "    <body name=\"chain" << n << "_rotor\" pos=\"" << ch.base_m[0] << " " << ch.base_m[1]
        << " 0\" quat=\"" << quat_z(ch.base_angle_rad + q1) << "\">\n"
        << "      <joint name=\"m" << n << "\" ref=\"" << q1 << "\" damping=\"0\" frictionloss=\""
        << (fl ? f.coulomb_active_Nm : 0.0) << "\"/>\n"
        << "      <inertial pos=\"0 0 0\" mass=\"0.001\" diaginertia=\"" << J_m << " " << J_m << " "
        << J_m << "\"/>\n";
    const double I1 = M.I1_kgm2 - J_m;
    x << "    <body name=\"chain" << n << "_link1\" pos=\"";
    if (compliant)
      x << "0 0 0\">\n";
    else
      x << ch.base_m[0] << " " << ch.base_m[1] << " 0\" quat=\"" << quat_z(ch.base_angle_rad + q1) << "\">\n";
    // damping 0: the bridge applies the viscous friction explicitly (see Sim::substep).
    x << "      <joint name=\"q" << n << "1\" ref=\"" << (compliant ? 0.0 : q1) << "\" damping=\"0\" frictionloss=\""
      << (fl && !compliant ? f.coulomb_active_Nm : 0.0) << "\"/>\n"
      << "      <inertial pos=\"" << com.s1_m << " 0 0\" mass=\"" << M.m1_kg << "\" diaginertia=\""
      << I1 << " " << I1 << " " << I1 << "\"/>\n"
      << "      <geom type=\"capsule\" fromto=\"0 0 0 " << ch.l1_m << " 0 0\" size=\""
      << sim.geometry.link1_radius_m << "\"/>\n"
      << "      <body name=\"chain" << n << "_link2\" pos=\"" << ch.l1_m << " 0 0\" quat=\""
      << quat_z(q2) << "\">\n"
      ;
    // Elbow play (ClearanceConfig): two slides before the hinge, their axes link 1's x and y (the
    // body frame is turned by q2 against link 1), so the offset is in link 1's frame.
    if (sim.clearance.elbow_play_mm > 0.0)
      x << "        <joint name=\"r" << n << "x\" type=\"slide\" axis=\"" << std::cos(q2) << " " << -std::sin(q2)
        << " 0\" ref=\"0\" damping=\"0\"/>\n"
        << "        <joint name=\"r" << n << "y\" type=\"slide\" axis=\"" << std::sin(q2) << " " << std::cos(q2)
        << " 0\" ref=\"0\" damping=\"0\"/>\n";
    x << "        <joint name=\"q" << n << "2\" ref=\"" << q2 << "\" damping=\"0\" frictionloss=\""
      << (fl ? f.coulomb_passive_Nm : 0.0) << "\"/>\n";
    // A flexible link 2 (StructureConfig): the inner half here, the outer half as a child on the
    // bending hinge f<n> at mid-length; each half m2/2 at s2 -+ l2/4 with (I2 - m2 l2^2/16)/2, so
    // that mass, centre of mass and inertia are the link's at zero deflection.
    const bool flex = sim.structure.link2_stiffness_Nm_per_rad > 0.0;
    const double lh = 0.5 * ch.l2_m;
    if (!flex) {
      x << "        <inertial pos=\"" << com.s2_m << " 0 0\" mass=\"" << M.m2_kg << "\" diaginertia=\""
        << M.I2_kgm2 << " " << M.I2_kgm2 << " " << M.I2_kgm2 << "\"/>\n"
        << "        <geom type=\"capsule\" fromto=\"0 0 0 " << ch.l2_m << " 0 0\" size=\""
        << sim.geometry.link2_radius_m << "\"/>\n";
    } else {
      const double Ih = 0.5 * (M.I2_kgm2 - M.m2_kg * ch.l2_m * ch.l2_m / 16.0);
      if (!(Ih > 0.0))
        throw std::runtime_error("sim.structure.link2_stiffness_Nm_per_rad: link 2's inertia I2_kgm2 = " +
                                 std::to_string(M.I2_kgm2) + " is below m2 l2^2 / 16: cannot split it in halves");
      x << "        <inertial pos=\"" << com.s2_m - 0.25 * ch.l2_m << " 0 0\" mass=\"" << 0.5 * M.m2_kg
        << "\" diaginertia=\"" << Ih << " " << Ih << " " << Ih << "\"/>\n"
        << "        <geom type=\"capsule\" fromto=\"0 0 0 " << lh << " 0 0\" size=\""
        << sim.geometry.link2_radius_m << "\"/>\n"
        << "        <body name=\"chain" << n << "_link2b\" pos=\"" << lh << " 0 0\">\n"
        << "        <joint name=\"f" << n << "\" ref=\"0\" damping=\"0\"/>\n"
        << "        <inertial pos=\"" << com.s2_m - 0.25 * ch.l2_m << " 0 0\" mass=\"" << 0.5 * M.m2_kg
        << "\" diaginertia=\"" << Ih << " " << Ih << " " << Ih << "\"/>\n"
        << "        <geom type=\"capsule\" fromto=\"0 0 0 " << lh << " 0 0\" size=\""
        << sim.geometry.link2_radius_m << "\"/>\n";
    }
    if (i == 0) {
      // Platform frame E, placed so that its joint at c_1 sits on link 2's end.
      const Vec2 c1 = model.platform_joint(0);
      const Vec2 pos = Vec2(flex ? lh : ch.l2_m, 0.0) - rot(q3, c1);
      const Eigen::Matrix3d R_E_S = core::rotation_xyz_intrinsic<double>(
          imu.euler_xyz_deg[0] * core::kDegToRad, imu.euler_xyz_deg[1] * core::kDegToRad,
          imu.euler_xyz_deg[2] * core::kDegToRad);
      const Eigen::Quaterniond qs(R_E_S);
      x << "        <body name=\"platform\" pos=\"" << pos[0] << " " << pos[1] << " 0\" quat=\""
        << quat_z(q3) << "\">\n"
        << "          <joint name=\"q13\" pos=\"" << c1[0] << " " << c1[1] << " 0\" ref=\"" << q3
        << "\"/>\n"
        << "          <inertial pos=\"0 0 0\" mass=\"" << M.mP_kg << "\" diaginertia=\"" << M.IP_kgm2
        << " " << M.IP_kgm2 << " " << M.IP_kgm2 << "\"/>\n"
        << "          <geom type=\"cylinder\" size=\"" << sim.geometry.platform_radius_m
        << " 0.01\" rgba=\"0.3 0.5 0.9 1\"/>\n"
        << "          <site name=\"imu\" pos=\"" << imu.position_m[0] << " " << imu.position_m[1]
        << " " << imu.position_m[2] << "\" quat=\"" << qs.w() << " " << qs.x() << " " << qs.y()
        << " " << qs.z() << "\"/>\n"
        << "        </body>\n";
    }
    if (flex) x << "        </body>\n";
    x << "      </body>\n    </body>\n";
    if (compliant) x << "    </body>\n";
  }
  x << "  </worldbody>\n  <equality>\n";
  for (int i = 1; i < kNumChains; ++i) {
    const Vec2 c = model.platform_joint(i);
    x << "    <connect body1=\"platform\" body2=\"chain" << i + 1
      << (sim.structure.link2_stiffness_Nm_per_rad > 0.0 ? "_link2b" : "_link2") << "\" anchor=\"" << c[0]
      << " " << c[1] << " 0\" solref=\"" << sim.eq_timeconst_s << " " << sim.eq_dampratio
      << "\" solimp=\"" << sim.eq_solimp[0] << " " << sim.eq_solimp[1] << " " << sim.eq_solimp[2]
      << "\"/>\n";
  }
  x << "  </equality>\n  <actuator>\n";
  for (int i = 1; i <= kNumChains; ++i)
    x << "    <motor name=\"motor" << i << "\" joint=\""
      << (sim.drive.stiffness_Nm_per_rad > 0.0 ? "m" : "q") << i
      << (sim.drive.stiffness_Nm_per_rad > 0.0 ? "" : "1") << "\" gear=\"1\"/>\n";
  x << "  </actuator>\n  <sensor>\n"
    << "    <accelerometer name=\"imu_acc\" site=\"imu\"/>\n"
    << "    <gyro name=\"imu_gyro\" site=\"imu\"/>\n"
    << "  </sensor>\n</mujoco>\n";
  return x.str();
}

Sim::Sim(const core::RobotConfig& robot, const SimConfig& sim, const ObstacleConfig& obstacle,
         const Vec3& x0, double sample_period_s)
    : robot_(robot),
      sim_(sim),
      T_(sample_period_s),
      T_ns_(std::llround(sample_period_s * 1e9)),
      obstacle_(obstacle),
      model_(robot) {
  if (sim.drive.stiffness_Nm_per_rad > 0.0) {
    // The rotor is part of I1; the coupling's mode must stay well inside the explicit step's
    // stability (omega h < 2 for the symplectic Euler step; 0.5 here).
    const double J = sim.drive.rotor_inertia_kgm2, I1 = robot.mass.I1_kgm2;
    if (!(J < I1))
      throw std::runtime_error("sim.drive.rotor_inertia_kgm2 = " + std::to_string(J) +
                               " kg m^2: expected below the robot file's I1_kgm2 = " + std::to_string(I1));
    const double w = std::sqrt(sim.drive.stiffness_Nm_per_rad * (1.0 / J + 1.0 / (I1 - J)));
    const double h = T_ / sim.substeps;
    if (w * h > 0.5)
      throw std::runtime_error("sim.drive.stiffness_Nm_per_rad = " + std::to_string(sim.drive.stiffness_Nm_per_rad) +
                               ": the coupling's mode (" + std::to_string(w / (2.0 * M_PI)) +
                               " Hz) is too fast for " + std::to_string(sim.substeps) +
                               " substeps (omega h = " + std::to_string(w * h) +
                               " > 0.5): raise sim.substeps or lower the stiffness");
  }
  if (sim.structure.link2_stiffness_Nm_per_rad > 0.0) {
    // The outer half's own mode about the bending hinge (the platform's share only slows it).
    const double l2 = robot.chains[0].l2_m, m2 = robot.mass.m2_kg;
    const double Ih = 0.5 * (robot.mass.I2_kgm2 - m2 * l2 * l2 / 16.0);
    const double r = robot.com.s2_m - 0.25 * l2;
    const double w = std::sqrt(sim.structure.link2_stiffness_Nm_per_rad / (Ih + 0.5 * m2 * r * r));
    const double h = T_ / sim.substeps;
    if (w * h > 0.5)
      throw std::runtime_error("sim.structure.link2_stiffness_Nm_per_rad = " +
                               std::to_string(sim.structure.link2_stiffness_Nm_per_rad) + ": the bending mode (up to " +
                               std::to_string(w / (2.0 * M_PI)) + " Hz) is too fast for " + std::to_string(sim.substeps) +
                               " substeps (omega h = " + std::to_string(w * h) + " > 0.5)");
  }
  // Exact discretisation of the first-order current loop over one substep.
  drive_gain_ = 1.0 - std::exp(-2.0 * M_PI * sim.drive.current_bandwidth_hz * T_ / sim.substeps);
  xml_ = make_mjcf(robot, sim, obstacle, x0, T_);
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const char* fname = "reflex_bench.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), fname, static_cast<int>(xml_.size())) != 0)
    throw std::runtime_error("MuJoCo VFS: cannot allocate the model file");
  const int idx = mj_findFileVFS(vfs.get(), fname);
  std::memcpy(vfs->filedata[idx], xml_.data(), xml_.size());
  char err[1000] = "";
  m_ = mj_loadXML(fname, vfs.get(), err, sizeof err);
  mj_deleteVFS(vfs.get());
  if (!m_) throw std::runtime_error(std::string("MuJoCo rejected the generated MJCF: ") + err);
  d_ = mj_makeData(m_);
  elbow_r_.fill(Vec2::Zero());  // Eigen members are not zeroed by value-initialisation
  elbow_f_.fill(Vec2::Zero());
  rk4_ = sim.integrator == "rk4";
  if (rk4_) mjcb_passive = &Sim::passive_callback;  // a no-op for any other model (see there)
  tanh_coulomb_ = sim.coulomb_model == "tanh";
  for (int i = 0; i < kNumChains; ++i) {
    const std::string n = std::to_string(i + 1);
    const int j1 = mj_name2id(m_, mjOBJ_JOINT, ("q" + n + "1").c_str());
    const int j2 = mj_name2id(m_, mjOBJ_JOINT, ("q" + n + "2").c_str());
    jq1_[i] = m_->jnt_qposadr[j1];
    jq2_[i] = m_->jnt_qposadr[j2];
    const int jm = mj_name2id(m_, mjOBJ_JOINT, ("m" + n).c_str());
    jm_[i] = jm >= 0 ? m_->jnt_qposadr[jm] : -1;
    const int jf = mj_name2id(m_, mjOBJ_JOINT, ("f" + n).c_str());
    jf_[i] = jf >= 0 ? m_->jnt_qposadr[jf] : -1;
    link2b_id_[i] = mj_name2id(m_, mjOBJ_BODY, ("chain" + n + "_link2b").c_str());
    const int jr = mj_name2id(m_, mjOBJ_JOINT, ("r" + n + "x").c_str());
    jr_[i] = jr >= 0 ? m_->jnt_qposadr[jr] : -1;
  }
  jq13_ = m_->jnt_qposadr[mj_name2id(m_, mjOBJ_JOINT, "q13")];
  for (int b = 0; b < kNumBodies; ++b) body_id_[b] = mj_name2id(m_, mjOBJ_BODY, body_name(b));
  sens_acc_ = m_->sensor_adr[mj_name2id(m_, mjOBJ_SENSOR, "imu_acc")];
  sens_gyro_ = m_->sensor_adr[mj_name2id(m_, mjOBJ_SENSOR, "imu_gyro")];
  // Hinge joints only: qpos and qvel addresses coincide. qpos0 = the assembled pose x0.
  mj_resetData(m_, d_);
  mj_forward(m_, d_);
  if (sim.clearance.elbow_play_mm > 0.0) {
    // The bearing contact's mode must stay inside the explicit step's stability like the
    // couplings': omega h <= 0.5 with the slide's effective mass 1 / (M^-1)_jj (without the loop
    // closures, which only add mass: a bound on the safe side).
    std::vector<mjtNum> unit(m_->nv, 0.0), sol(m_->nv, 0.0);
    elbow_mass_kg_ = 1e300;
    for (int i = 0; i < kNumChains; ++i)
      for (int j = 0; j < 2; ++j) {
        std::fill(unit.begin(), unit.end(), 0.0);
        unit[jr_[i] + j] = 1.0;
        mj_solveM(m_, d_, sol.data(), unit.data(), 1);
        elbow_mass_kg_ = std::min(elbow_mass_kg_, 1.0 / sol[jr_[i] + j]);
      }
    const double h = T_ / sim.substeps, k = sim.clearance.stiffness_N_per_m;
    const double w = std::sqrt(k / elbow_mass_kg_);
    if (w * h > 0.5 || h * sim.clearance.damping_Ns_per_m / elbow_mass_kg_ > 0.5)
      throw std::runtime_error("sim.clearance.stiffness_N_per_m = " + std::to_string(k) + ", damping_Ns_per_m = " +
                               std::to_string(sim.clearance.damping_Ns_per_m) + ": the elbow bearing's mode (" +
                               std::to_string(w / (2.0 * M_PI)) + " Hz on " + std::to_string(elbow_mass_kg_) +
                               " kg) is too fast for " + std::to_string(sim.substeps) + " substeps (omega h = " +
                               std::to_string(w * h) + ", h d / m = " +
                               std::to_string(h * sim.clearance.damping_Ns_per_m / elbow_mass_kg_) +
                               ", each at most 0.5): raise sim.substeps or lower them");
  }
}

Sim::~Sim() {
  if (d_) mj_deleteData(d_);
  if (m_) mj_deleteModel(m_);
}

double Sim::time_s() const { return d_->time; }

void Sim::kinematics(Kin& k) const {
  const double* qp = d_->qpos;
  const double* qv = d_->qvel;
  for (int i = 0; i < kNumChains; ++i) {
    const core::ChainConfig& ch = robot_.chains[i];
    k.alpha[i] = ch.base_angle_rad + link_angle(qp, i);
    k.beta[i] = k.alpha[i] + qp[jq2_[i]];
    k.alphad[i] = link_angle(qv, i);
    k.betad[i] = k.alphad[i] + qv[jq2_[i]];
    k.B1[i] = ch.base_m + ch.l1_m * e(k.alpha[i]);
    k.Bd[i] = ch.l1_m * k.alphad[i] * perp(e(k.alpha[i]));
    if (jr_[i] >= 0) {  // elbow play: link 2's hinge is offset from link 1's end
      k.rw[i] = rot(k.alpha[i], Vec2(qp[jr_[i]], qp[jr_[i] + 1]));
      k.rdw[i] = rot(k.alpha[i], Vec2(qv[jr_[i]], qv[jr_[i] + 1]));
      k.Bd[i] += k.alphad[i] * perp(k.rw[i]) + k.rdw[i];
    } else {
      k.rw[i] = k.rdw[i] = Vec2::Zero();
    }
    k.B[i] = k.B1[i] + k.rw[i];
    if (jf_[i] < 0) {
      k.gamma[i] = k.beta[i];
      k.gammad[i] = k.betad[i];
      k.C[i] = k.B[i] + ch.l2_m * e(k.beta[i]);
    } else {  // flexible link 2: two halves
      k.gamma[i] = k.beta[i] + qp[jf_[i]];
      k.gammad[i] = k.betad[i] + qv[jf_[i]];
      k.C[i] = k.B[i] + 0.5 * ch.l2_m * (e(k.beta[i]) + e(k.gamma[i]));
    }
  }
  const Vec2 c1 = robot_.platform.joint_radius_m * e(robot_.platform.joint_angles_rad[0]);
  // Absolute angles add up to phi + 2 pi n: wrap to (-pi, pi] like the core model.
  const double phi = std::remainder(k.gamma[0] + qp[jq13_], 2.0 * 3.14159265358979323846);
  const double phid = k.gammad[0] + qv[jq13_];
  const Vec2 Rc = rot(phi, c1);
  const Vec2 p = k.C[0] - Rc;
  const core::ChainConfig& ch = robot_.chains[0];
  const Vec2 pd = jf_[0] < 0 ? Vec2(k.Bd[0] + ch.l2_m * k.betad[0] * perp(e(k.beta[0])) - phid * perp(Rc))
                             : Vec2(k.Bd[0] +
                                    0.5 * ch.l2_m * (k.betad[0] * perp(e(k.beta[0])) + k.gammad[0] * perp(e(k.gamma[0]))) -
                                    phid * perp(Rc));
  k.x = Vec3(p[0], p[1], phi);
  k.xd = Vec3(pd[0], pd[1], phid);
}

void Sim::true_platform_state(Vec3& x, Vec3& xd) const {
  Kin k;
  kinematics(k);
  x = k.x;
  xd = k.xd;
}

void Sim::platform_state(Vec3& x, Vec3& xd) const {
  true_platform_state(x, xd);
  if (jr_[0] < 0) return;  // no elbow play: the chains fix the platform
  // With elbow play the true platform rattles in the play; fed back (non-collocated, through
  // the chain) the controller drove that rattle into a growing oscillation. The bench's
  // controller only knows its joint angles: the forward kinematics of the link-1 angles (the
  // rotor's plus the coupling's deflection: the rotor mode stays out of the feedback, as before).
  Vec3 qa, qda;
  for (int i = 0; i < kNumChains; ++i) {
    qa[i] = link_angle(d_->qpos, i);  // ref = the IK angles: model.h's convention
    qda[i] = link_angle(d_->qvel, i);
  }
  Vec3 xf = x;
  if (model_.forward_kinematics(qa, xf) != core::FkStatus::kConverged) return;
  if (!model_.kinematics(xf, Vec3::Zero(), ws_enc_)) return;
  x = xf;
  xd = ws_enc_.J_qa_x.partialPivLu().solve(qda);
}

double Sim::contacts(const Kin& k, SampleTruth* truth, mjtNum* target) {
  if (!obstacle_.enabled) return 0.0;
  double sum_n = 0.0;
  const Vec2 o = obstacle_.position_m;
  const BodyGeometryConfig& g = sim_.geometry;
  const Vec2 p(k.x[0], k.x[1]);
  for (int b = 0; b < kNumBodies; ++b) {
    // Closest point Q on the body's core (segment or centre) to the obstacle axis.
    Vec2 Q;
    double r_body;
    if (b == 0) {
      Q = p;
      r_body = g.platform_radius_m;
    } else {
      const int i = (b - 1) / 2;
      const bool link1 = (b - 1) % 2 == 0;
      const Vec2 P0 = link1 ? robot_.chains[i].base_m : k.B[i];
      const Vec2 P1 = link1 ? k.B1[i] : k.C[i];
      const Vec2 d = P1 - P0;
      const double t = std::clamp((o - P0).dot(d) / d.squaredNorm(), 0.0, 1.0);
      Q = P0 + t * d;
      r_body = link1 ? g.link1_radius_m : g.link2_radius_m;
    }
    const Vec2 dq = Q - o;
    const double dist = dq.norm();
    const double pen = obstacle_.radius_m + r_body - dist;
    if (pen <= 0.0 || dist < 1e-12) continue;
    const Vec2 n = dq / dist;  // from the obstacle towards the body
    const Vec2 Pc = Q - r_body * n;
    // Velocity of the body point at Pc.
    Vec2 v;
    if (b == 0) {
      v = Vec2(k.xd[0], k.xd[1]) + k.xd[2] * perp(Pc - p);
    } else {
      const int i = (b - 1) / 2;
      const Vec2 A = robot_.chains[i].base_m;
      if ((b - 1) % 2 == 0) v = k.alphad[i] * perp(Pc - A);
      else v = k.Bd[i] + k.betad[i] * perp(Pc - k.B[i]);
    }
    // v.dot(n) < 0: the body moves into the obstacle (the penetration grows).
    const double fn = contact_normal_force(obstacle_, pen, -v.dot(n));
    const Vec2 t = perp(n);
    const double ft =
        -obstacle_.friction_coeff * fn * std::tanh(v.dot(t) / obstacle_.friction_velocity_mps);
    const Vec2 F = fn * n + ft * t;
    const mjtNum force[3] = {F[0], F[1], 0.0}, torque[3] = {0.0, 0.0, 0.0};
    const mjtNum point[3] = {Pc[0], Pc[1], 0.0};
    int body = body_id_[b];
    if (b > 0 && (b - 1) % 2 == 1) {  // link 2: its outer half if flexible and hit there
      const int i = (b - 1) / 2;
      if (link2b_id_[i] >= 0 && (Pc - k.B[i]).norm() > 0.5 * robot_.chains[i].l2_m) body = link2b_id_[i];
    }
    mj_applyFT(m_, d_, force, torque, point, body, target);
    if (fn > 0.0) sum_n += F.norm();
    if (truth && fn > 0.0) {
      ContactInfo& c = truth->contacts[truth->n_contacts++];
      c.body = b;
      c.point_m = Pc;
      c.force_N = F;
      c.penetration_m = pen;
      truth->body_mask |= 1u << b;
      truth->contact_force_n += F.norm();
    }
  }
  return sum_n;
}

double Sim::loop_error() const {
  Kin k;
  kinematics(k);
  double err = 0.0;
  for (int i = 1; i < kNumChains; ++i) {
    const Vec2 Cp = Vec2(k.x[0], k.x[1]) + rot(k.x[2], model_.platform_joint(i));
    err = std::max(err, (k.C[i] - Cp).norm());
  }
  return err;
}

bool interval_mean(const double* t, const Vec3* y, int n, double a, double b, Vec3& out) {
  if (n < 1) return false;
  a = std::max(a, t[0]);
  b = std::min(b, t[n - 1]);
  if (n == 1 || b <= a) {
    if (n >= 1 && b == a && a >= t[0] && a <= t[n - 1]) {  // a point: the value there
      for (int j = 0; j + 1 < n; ++j)
        if (t[j + 1] >= a) {
          const double u = t[j + 1] > t[j] ? (a - t[j]) / (t[j + 1] - t[j]) : 0.0;
          out = y[j] + u * (y[j + 1] - y[j]);
          return true;
        }
      out = y[n - 1];
      return true;
    }
    return false;
  }
  Vec3 sum = Vec3::Zero();
  for (int j = 0; j + 1 < n; ++j) {
    const double lo = std::max(a, t[j]), hi = std::min(b, t[j + 1]);
    if (hi <= lo) continue;
    const double span = t[j + 1] - t[j];
    const Vec3 ylo = y[j] + ((lo - t[j]) / span) * (y[j + 1] - y[j]);
    const Vec3 yhi = y[j] + ((hi - t[j]) / span) * (y[j + 1] - y[j]);
    sum += 0.5 * (hi - lo) * (ylo + yhi);  // exact for the linear piece
  }
  out = sum / (b - a);
  return true;
}

void Sim::board_window(SampleTruth& truth) {
  // Board samples at tau_m = m L; each is the mean of the signal over (tau_m - L, tau_m]; sample k
  // is the mean of those with tau_m in (t_k - T, t_k]. Integer nanoseconds: no drift of phase.
  const std::int64_t L_ns = std::llround(1e9 / sim_.imu.rate_hz);
  const std::int64_t tk_ns = sample_k_ * T_ns_;
  const std::int64_t m_hi = tk_ns >= 0 ? tk_ns / L_ns : -1;
  std::int64_t m_lo = (tk_ns - T_ns_) / L_ns + 1;
  if (tk_ns - T_ns_ < 0) m_lo = 0;
  Vec3 f = Vec3::Zero(), w = Vec3::Zero(), a = Vec3::Zero();
  int n = 0;
  double cmax = 0.0;
  for (std::int64_t m = m_lo; m <= m_hi; ++m) {
    const double hi = 1e-9 * static_cast<double>(m * L_ns), lo = hi - 1e-9 * static_cast<double>(L_ns);
    Vec3 vf, vw, va;
    if (!interval_mean(h_t_.data(), h_f_.data(), h_n_, lo, hi, vf)) continue;
    interval_mean(h_t_.data(), h_w_.data(), h_n_, lo, hi, vw);
    interval_mean(h_t_.data(), h_xdd_.data(), h_n_, lo, hi, va);
    f += vf;
    w += vw;
    a += va;
    ++n;
    for (int j = 0; j < h_n_; ++j)
      if (h_t_[j] > lo - 1e-12 && h_t_[j] <= hi + 1e-12) cmax = std::max(cmax, h_contact_[j]);
  }
  if (n == 0) {  // no board sample yet (the very start): the newest reading
    truth.f_S = h_f_[h_n_ - 1];
    truth.omega_S = h_w_[h_n_ - 1];
    truth.xdd_mean = h_xdd_[h_n_ - 1];
    truth.contact_force_window_n = h_contact_[h_n_ - 1];
    return;
  }
  truth.f_S = f / n;
  truth.omega_S = w / n;
  truth.xdd_mean = a / n;
  truth.contact_force_window_n = cmax;
}

double Sim::window_weight(int j) const {
  // IMU window: the trapezoid over [t_k - T/2, t_k + T/2] on the substep grid, j = substep
  // relative to the sample start (weights sum to 1; ends half-weighted when substeps is even).
  const int S = sim_.substeps, a = 2 * std::abs(j);
  if (a < S) return 1.0 / S;
  if (a == S) return 0.5 / S;
  return 0.0;
}

namespace {
// The Sim whose RK4 step is running on this thread (mjcb_passive is one global for the process).
thread_local Sim* tls_rk_sim = nullptr;
}  // namespace

void Sim::passive_callback(const mjModel_* m, mjData_* d) {
  Sim* self = tls_rk_sim;
  if (!self || self->m_ != m || self->d_ != d) return;  // another model's step: not ours
  Kin k;
  self->kinematics(k);
  SampleTruth* tp = self->rk_first_ ? self->rk_truth_ : nullptr;
  const double c = self->joint_forces(k, tp, d->qfrc_passive, true);
  if (self->rk_first_) {
    self->rk_k_ = k;
    self->rk_contact_n_ = c;
  }
}

double Sim::joint_forces(const Kin& k, SampleTruth* tp, mjtNum* target, bool with_ripple) {
  if (tp) {
    tp->n_contacts = 0;
    tp->body_mask = 0;
    tp->contact_force_n = 0.0;
  }
  const double contact_n = contacts(k, tp, target);
  // Joint friction, applied explicitly as a joint force (the joints' MJCF damping is 0). MuJoCo
  // 2.2's Euler integrator treats dof_damping implicitly, (M + h D) qacc' = M qacc, but reports
  // the explicit qacc: qacc and the IMU then differ from the acceleration that moves the robot
  // (h D / M, and the implicit part is not projected onto the loop closures). Explicitly, every
  // substep advances qvel by exactly h qacc. Stable: h (b + c / eps) / I_1 = 0.25 for the sim
  // robot at 4 substeps (1.0 at 1), below explicit Euler's limit of 2.
  const double eps = robot_.dynamics.coulomb_smoothing_radps;
  const bool ws_valid = tanh_coulomb_ && model_.kinematics(k.x, k.xd, ws_);
  for (int i = 0; i < kNumChains; ++i) {
    const core::ChainFriction& f = robot_.dynamics.friction[i];
    // Active-joint friction at the motor bearing (the rotor when the drive train is compliant).
    const int adr[2] = {motor_adr(i), jq2_[i]};
    const double c[2] = {f.coulomb_active_Nm, f.coulomb_passive_Nm};
    const double b[2] = {f.viscous_active_Nms, f.viscous_passive_Nms};
    for (int j = 0; j < 2; ++j) {
      // Viscous at MuJoCo's joint rate: dissipative in every mode, the constraint's included.
      const double qd = d_->qvel[adr[j]];
      double tf = -b[j] * qd;
      if (tanh_coulomb_) {
        // The tanh law at the loop-consistent joint rate (J_q_x xd at chain 1's platform
        // state), not at the soft constraint's slightly violating rate: near zero speed the
        // difference would flip the sign term.
        // (The rotor of a compliant drive train has its own rate.)
        const bool rotor = j == 0 && jm_[i] >= 0;
        const double qd_loop = ws_valid && !rotor ? ws_.qd[3 * i + j] : qd;
        tf -= c[j] * std::tanh(qd_loop / eps);
      }
      target[adr[j]] += tf;
    }
  }
  const DriveConfig& dr = sim_.drive;
  if (dr.stiffness_Nm_per_rad > 0.0)
    for (int i = 0; i < kNumChains; ++i)  // the coupling's torque between rotor and link 1
      target[jq1_[i]] -= dr.stiffness_Nm_per_rad * d_->qpos[jq1_[i]] + dr.damping_Nms_per_rad * d_->qvel[jq1_[i]];
  for (int i = 0; i < kNumChains; ++i)  // the elbow bearings (ClearanceConfig)
    if (jr_[i] >= 0) {
      const int a = jr_[i];
      const Vec2 r(d_->qpos[a], d_->qpos[a + 1]);
      const Vec2 F = clearance_force(sim_.clearance, r, Vec2(d_->qvel[a], d_->qvel[a + 1]));
      if (!rk4_ || rk_first_) {
        elbow_r_[i] = r;
        elbow_f_[i] = F;
      }
      target[a] += F[0];
      target[a + 1] += F[1];
    }
  const StructureConfig& sc = sim_.structure;
  if (sc.link2_stiffness_Nm_per_rad > 0.0)
    for (int i = 0; i < kNumChains; ++i)  // link 2's bending spring between its halves
      target[jf_[i]] -= sc.link2_stiffness_Nm_per_rad * d_->qpos[jf_[i]] + sc.link2_damping_Nms_per_rad * d_->qvel[jf_[i]];
  if (with_ripple && dr.ripple_Nm != 0.0)
    for (int i = 0; i < kNumChains; ++i)
      target[motor_adr(i)] += dr.ripple_Nm * std::sin(dr.ripple_cycles_per_rev * d_->qpos[motor_adr(i)]);
  return contact_n;
}

void Sim::substep(int s, const Vec3& tau, SampleTruth* tp) {
  // Servo drive (DriveConfig): the current loop follows the command with a first-order lag, and
  // the motor adds a ripple that the current does not show. tau_cur_ is what the drive measures.
  const DriveConfig& dr = sim_.drive;
  for (int i = 0; i < kNumChains; ++i)
    tau_cur_[i] = dr.current_bandwidth_hz > 0.0 ? tau_cur_[i] + drive_gain_ * (tau[i] - tau_cur_[i]) : tau[i];
  if (rk4_) {
    // RK4: the forces are a function of the state, evaluated by mjcb_passive at each of the
    // four stages (the ripple with them); the first evaluation is the substep's own state.
    for (int i = 0; i < kNumChains; ++i) d_->ctrl[i] = tau_cur_[i];
    mju_zero(d_->qfrc_applied, m_->nv);
    if (tp)
      for (int i = 0; i < kNumChains; ++i) {
        tp->q_a[i] = d_->qpos[motor_adr(i)];
        tp->qd_a[i] = d_->qvel[motor_adr(i)];
      }
    tls_rk_sim = this;
    rk_truth_ = tp;
    rk_first_ = true;
    mj_forward(m_, d_);  // qacc and the sensors of this state (mj_RungeKutta's first stage)
    rk_first_ = false;
    const Kin k = rk_k_;
    const double contact_n = rk_contact_n_;
    record(s, k, contact_n, tp);
    mj_RungeKutta(m_, d_, 4);
    tls_rk_sim = nullptr;
    return;
  }
  mj_step1(m_, d_);
  Kin k;
  kinematics(k);
  mju_zero(d_->qfrc_applied, m_->nv);
  const double contact_n = joint_forces(k, tp, d_->qfrc_applied, false);
  for (int i = 0; i < kNumChains; ++i) {
    const double ripple =
        dr.ripple_Nm != 0.0 ? dr.ripple_Nm * std::sin(dr.ripple_cycles_per_rev * d_->qpos[motor_adr(i)]) : 0.0;
    d_->ctrl[i] = tau_cur_[i] + ripple;
  }
  if (tp)
    for (int i = 0; i < kNumChains; ++i) {
      tp->q_a[i] = d_->qpos[motor_adr(i)];  // the motor's angle: what the encoder reads
      tp->qd_a[i] = d_->qvel[motor_adr(i)];
    }
  mj_step2(m_, d_);
  record(s, k, contact_n, tp);
}

void Sim::record(int s, const Kin& k, double contact_n, SampleTruth* tp) {
  // Platform acceleration of this substep's state from chain 1's qacc (exactly what the Euler
  // step integrates: qvel += h qacc).
  const double t_read = rk4_ ? d_->time : d_->time - m_->opt.timestep;  // the state's time
  const double* qa = d_->qacc;
  const core::ChainConfig& ch = robot_.chains[0];
  const double a1 = link_angle(qa, 0), b1 = a1 + qa[jq2_[0]];
  const double g1 = jf_[0] < 0 ? b1 : b1 + qa[jf_[0]], ph = g1 + qa[jq13_];
  const Vec2 c1 = robot_.platform.joint_radius_m * e(robot_.platform.joint_angles_rad[0]);
  const Vec2 Rc = rot(k.x[2], c1);
  const Vec2 ea = e(k.alpha[0]), eb = e(k.beta[0]);
  Vec2 pdd;
  if (jf_[0] < 0) {
    pdd = ch.l1_m * (a1 * perp(ea) - k.alphad[0] * k.alphad[0] * ea) +
          ch.l2_m * (b1 * perp(eb) - k.betad[0] * k.betad[0] * eb) -
          (ph * perp(Rc) - k.xd[2] * k.xd[2] * Rc);
  } else {
    const Vec2 eg = e(k.gamma[0]);
    pdd = ch.l1_m * (a1 * perp(ea) - k.alphad[0] * k.alphad[0] * ea) +
          0.5 * ch.l2_m * (b1 * perp(eb) - k.betad[0] * k.betad[0] * eb) +
          0.5 * ch.l2_m * (g1 * perp(eg) - k.gammad[0] * k.gammad[0] * eg) -
          (ph * perp(Rc) - k.xd[2] * k.xd[2] * Rc);
  }
  if (jr_[0] >= 0) {  // the elbow offset's acceleration, d2/dt2 (R(alpha) r)
    const Vec2 rdd = rot(k.alpha[0], Vec2(qa[jr_[0]], qa[jr_[0] + 1]));
    pdd += rdd + 2.0 * k.alphad[0] * perp(k.rdw[0]) + a1 * perp(k.rw[0]) - k.alphad[0] * k.alphad[0] * k.rw[0];
  }
  const Vec3 xdd(pdd[0], pdd[1], ph);
  Vec3 f_S, w_S;
  for (int j = 0; j < 3; ++j) {
    f_S[j] = d_->sensordata[sens_acc_ + j];
    w_S[j] = d_->sensordata[sens_gyro_ + j];
  }
  // Window sums: this substep is j = s of the current sample and j = s - S of the next one.
  const int S = sim_.substeps;
  if (sim_.imu.rate_hz > 0.0) {  // the history of readings for the board's windows
    if (h_n_ == kHist) {
      for (int j = 1; j < kHist; ++j) {
        h_t_[j - 1] = h_t_[j];
        h_f_[j - 1] = h_f_[j];
        h_w_[j - 1] = h_w_[j];
        h_xdd_[j - 1] = h_xdd_[j];
        h_contact_[j - 1] = h_contact_[j];
      }
      --h_n_;
    }
    h_t_[h_n_] = t_read;  // the reading's time: the state before this step
    h_f_[h_n_] = f_S;
    h_w_[h_n_] = w_S;
    h_xdd_[h_n_] = xdd;
    h_contact_[h_n_] = contact_n;
    ++h_n_;
  }
  for (Window* w : {&win_cur_, &win_next_}) {
    const double g = window_weight(w == &win_cur_ ? s : s - S);
    if (g == 0.0) continue;
    w->f_S += g * f_S;
    w->omega_S += g * w_S;
    w->xdd += g * xdd;
    w->weight += g;
    w->contact_max_n = std::max(w->contact_max_n, contact_n);
  }
  if (tp) {
    // Truth at the sample start: qacc belongs to that state and to tau.
    tp->x = k.x;
    tp->xd = k.xd;
    tp->xdd = xdd;
    tp->tau_m = tau_cur_;  // the current loop's torque (= tau with an ideal drive)
  }
}

void Sim::close_window(SampleTruth& truth) {
  // Normalised by the weight present: the first sample has no substeps before t_0.
  const double g = win_cur_.weight;
  truth.f_S = win_cur_.f_S / g;
  truth.omega_S = win_cur_.omega_S / g;
  truth.xdd_mean = win_cur_.xdd / g;
  truth.contact_force_window_n = win_cur_.contact_max_n;
}

void Sim::begin_sample(const Vec3& tau, SampleTruth& truth) {
  ++sample_k_;
  truth.loop_closure_err_m = loop_error();
  tau_ = tau;
  win_cur_ = win_next_;
  win_next_ = Window{};
  // The substeps up to t_k + T/2 complete the IMU window of this sample.
  const int n = sim_.substeps / 2 + 1;
  for (int s = 0; s < n; ++s) substep(s, tau, s == 0 ? &truth : nullptr);
  close_window(truth);
  if (sim_.imu.rate_hz > 0.0) board_window(truth);
  pending_ = sim_.substeps - n;
}

void Sim::finish_sample() {
  for (int s = sim_.substeps - pending_; s < sim_.substeps; ++s) substep(s, tau_, nullptr);
  pending_ = 0;
}

void Sim::step(const Vec3& tau, SampleTruth& truth) {
  finish_sample();
  begin_sample(tau, truth);
  finish_sample();
}

}  // namespace reflex::bridge
