// Robot description of a planar 3-RRR parallel robot: plain structs with defaults and units.
// Defaults are the IMES test bench of the reference paper (the same values as
// config/robots/imes_bench.yaml, README "Robot files"); YAML is read on top of
// them by reflex::config (services/config), which also validates.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

namespace reflex::core {

constexpr int kNumChains = 3;
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

using Vec2 = Eigen::Matrix<double, 2, 1>;
using Vec3 = Eigen::Matrix<double, 3, 1>;
using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat2 = Eigen::Matrix<double, 2, 2>;
using Mat3 = Eigen::Matrix<double, 3, 3>;
using Mat93 = Eigen::Matrix<double, 9, 3>;
using Mat23 = Eigen::Matrix<double, 2, 3>;

// Operational-space coordinate indices of x_E = [x, y, phi].
constexpr int kX = 0, kY = 1, kPhi = 2;

struct ChainConfig {
  Vec2 base_m{0.0, 0.0};       // [m] active joint A_i in world x-y
  double base_angle_rad = 0.0; // [rad] base frame orientation psi_i; q_i1 is measured from it
  double l1_m = 0.5816;        // [m] link 1 length A_i -> B_i, > 0
  double l2_m = 0.6198;        // [m] link 2 length B_i -> C_i, > 0
  int elbow = 1;               // +1 or -1: sign of sin(q_i2) (elbow configuration)
};

struct PlatformConfig {
  double joint_radius_m = 0.107;                         // [m] circle of the coupling joints C_i, > 0
  std::array<double, kNumChains> joint_angles_rad{0.0, 120.0 * kDegToRad, 240.0 * kDegToRad};
};

// Centre of mass along each link from its proximal joint (bench: 0.29 / 0.311 m).
struct ComConfig {
  double s1_m = 0.29;   // [m] link 1, 0 <= s1 <= l1
  double s2_m = 0.311;  // [m] link 2, 0 <= s2 <= l2
};

// Physical mass properties (used by the simulator to build its bodies and, if
// dynamics.inertial is not given, to derive the minimal parameters).
struct MassConfig {
  double m1_kg = 2.272;   // [kg] link 1, > 0
  double I1_kgm2 = 0.064; // [kg m^2] link 1 about its CoM (z), > 0
  double m2_kg = 0.75;    // [kg] link 2, > 0
  double I2_kgm2 = 0.024; // [kg m^2] link 2 about its CoM (z), > 0
  double mP_kg = 0.642;   // [kg] platform, > 0 (CoM at the platform origin)
  double IP_kgm2 = 0.0037;// [kg m^2] platform about its CoM (z), > 0
};

// Minimal inertial parameters (docs/testbench.md), identical chains:
// th1 = I1 + m1 s1^2 + m2 l1^2 + I2 + m2 s2^2, th2 = I2 + m2 s2^2, th3 = m2 l1 s2,
// th4 = m_platform, th5 = I_platform.
constexpr int kNumInertial = 5;
constexpr int kNumFrictionPerChain = 4;
constexpr int kNumFriction = kNumChains * kNumFrictionPerChain;  // 12
constexpr int kNumParams = kNumInertial + kNumFriction;          // 17 columns of the regressor

// Friction per chain in the order of docs/testbench.md.
struct ChainFriction {
  double viscous_active_Nms = 0.0;  // [Nm s/rad] at q_i1, >= 0
  double viscous_passive_Nms = 0.0; // [Nm s/rad] at q_i2, >= 0
  double coulomb_active_Nm = 0.0;   // [Nm] at q_i1, >= 0
  double coulomb_passive_Nm = 0.0;  // [Nm] at q_i2, >= 0
};

struct DynamicsConfig {
  // th1..th5 [kg m^2, kg m^2, kg m^2, kg, kg m^2], th1 and th3 at the chains' mean link-1 length
  // (each chain's own follow from them, see Model::chain_kappa).
  std::array<double, kNumInertial> inertial{};
  std::array<ChainFriction, kNumChains> friction{};
  // [rad/s] Coulomb sign smoothed as tanh(qd / eps); small, > 0.
  double coulomb_smoothing_radps = 1e-2;
  // [m/s^2] gravity in world frame 0; only its x-y part does work on the planar motion
  // (zero for the horizontal bench). The IMU always sees the full vector.
  Vec3 gravity_mps2{0.0, 0.0, -9.81};
  // [kg m] first moments m1 s1 + m2 l1 and m2 s2 for the in-plane gravity term g_x.
  double first_moment_link1_kgm = 2.272 * 0.29 + 0.75 * 0.5816;
  double first_moment_link2_kgm = 0.75 * 0.311;

  // Parameter vector in regressor column order: th1..th5, then per chain
  // [viscous active, viscous passive, coulomb active, coulomb passive].
  Eigen::Matrix<double, kNumParams, 1> theta() const;
  void set_theta(const Eigen::Matrix<double, kNumParams, 1>& th);
};

struct ImuMountingConfig {
  Vec3 position_m{0.0, 0.0, -0.1};   // [m] (E)p_S, IMU position in the platform frame E
  Vec3 euler_xyz_deg{0.0, 0.0, 0.0}; // [deg] intrinsic x-y-z Euler angles of S relative to E
};

struct LimitsConfig {
  double max_radius_m = 0.35;               // [m] |(x, y)| of the task space
  double max_phi_rad = 29.0 * kDegToRad;    // [rad] |phi|
  double q_a_min_rad = -35.0 * kDegToRad;   // [rad] active joint range
  double q_a_max_rad = 150.0 * kDegToRad;   // [rad]
  // Singularity guards (dimensionless, see kinematics.h for the normalisation).
  double min_det_dk = 0.2;   // direct-kinematics (platform) measure, >= this
  double min_det_ik = 0.15;  // inverse-kinematics (chain) measure, >= this
};

struct RobotConfig {
  std::string name = "imes_3rrr";
  std::array<ChainConfig, kNumChains> chains{};
  PlatformConfig platform{};
  ComConfig com{};
  MassConfig mass{};
  DynamicsConfig dynamics{};
  ImuMountingConfig imu{};
  LimitsConfig limits{};
  Vec3 home_x{0.0, 0.0, 0.0};  // [m, m, rad] home pose, must be reachable and non-singular

  // [m] the chains' mean link-1 length: th1, th3 refer to it (Model::chain_kappa).
  double mean_l1_m() const;

  // The IMES bench with identified link lengths (docs/testbench.md), minimal parameters from `mass`.
  static RobotConfig imes_bench();
};

// th1..th5 from physical mass properties (the definitions above).
std::array<double, kNumInertial> minimal_inertial(const MassConfig& m, const ComConfig& c,
                                                  double l1_m);

}  // namespace reflex::core
