#include "reflex/core/robot_config.h"

#include <cmath>

namespace reflex::core {

Eigen::Matrix<double, kNumParams, 1> DynamicsConfig::theta() const {
  Eigen::Matrix<double, kNumParams, 1> th;
  for (int k = 0; k < kNumInertial; ++k) th[k] = inertial[k];
  for (int i = 0; i < kNumChains; ++i) {
    const int o = kNumInertial + kNumFrictionPerChain * i;
    th[o + 0] = friction[i].viscous_active_Nms;
    th[o + 1] = friction[i].viscous_passive_Nms;
    th[o + 2] = friction[i].coulomb_active_Nm;
    th[o + 3] = friction[i].coulomb_passive_Nm;
  }
  return th;
}

void DynamicsConfig::set_theta(const Eigen::Matrix<double, kNumParams, 1>& th) {
  for (int k = 0; k < kNumInertial; ++k) inertial[k] = th[k];
  for (int i = 0; i < kNumChains; ++i) {
    const int o = kNumInertial + kNumFrictionPerChain * i;
    friction[i].viscous_active_Nms = th[o + 0];
    friction[i].viscous_passive_Nms = th[o + 1];
    friction[i].coulomb_active_Nm = th[o + 2];
    friction[i].coulomb_passive_Nm = th[o + 3];
  }
}

std::array<double, kNumInertial> minimal_inertial(const MassConfig& m, const ComConfig& c,
                                                  double l1_m) {
  const double th2 = m.I2_kgm2 + m.m2_kg * c.s2_m * c.s2_m;
  return {m.I1_kgm2 + m.m1_kg * c.s1_m * c.s1_m + m.m2_kg * l1_m * l1_m + th2, th2,
          m.m2_kg * l1_m * c.s2_m, m.mP_kg, m.IP_kgm2};
}

double RobotConfig::mean_l1_m() const {
  double l1 = 0.0;
  for (const ChainConfig& ch : chains) l1 += ch.l1_m / kNumChains;
  return l1;
}

RobotConfig RobotConfig::imes_bench() {
  RobotConfig r;
  const double base[3][2] = {{0.6877, 0.0}, {-0.3541, 0.5948}, {-0.3283, -0.5801}};
  const double psi_deg[3] = {90.0, 210.7631, 330.4901};
  const double l1[3] = {0.58152, 0.58121, 0.58215};
  const double l2[3] = {0.62002, 0.61964, 0.61975};
  for (int i = 0; i < kNumChains; ++i) {
    r.chains[i].base_m = Vec2(base[i][0], base[i][1]);
    r.chains[i].base_angle_rad = psi_deg[i] * kDegToRad;
    r.chains[i].l1_m = l1[i];
    r.chains[i].l2_m = l2[i];
    r.chains[i].elbow = 1;
  }
  const double l1_mean = r.mean_l1_m();
  r.dynamics.inertial = minimal_inertial(r.mass, r.com, l1_mean);
  r.dynamics.friction[0] = {0.00165, 0.0983, 0.565, 0.0};
  r.dynamics.friction[1] = {0.00076, 0.2236, 0.645, 0.0381};
  r.dynamics.friction[2] = {0.00107, 0.0586, 0.590, 0.0};
  r.dynamics.first_moment_link1_kgm = r.mass.m1_kg * r.com.s1_m + r.mass.m2_kg * l1_mean;
  r.dynamics.first_moment_link2_kgm = r.mass.m2_kg * r.com.s2_m;
  return r;
}

}  // namespace reflex::core
