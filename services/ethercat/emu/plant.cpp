#include "plant.h"

#include <cmath>

namespace reflex::ethercat::emu {

FirstOrderPlant::FirstOrderPlant(const Params& p) : p_(p), q_(p.q0_rad) {}

void FirstOrderPlant::step(double dt_s, const PlantInput& in) {
  const double a = 1.0 - std::exp(-dt_s / p_.current_loop_s);
  for (int i = 0; i < 3; ++i) {
    const double target = in.enabled[i] ? in.tau_Nm[i] : 0.0;
    tau_[i] += a * (target - tau_[i]);
    qdd_[i] = (tau_[i] - p_.damping_Nms * qd_[i]) / p_.inertia_kgm2;
    qd_[i] += dt_s * qdd_[i];  // semi-implicit Euler
    q_[i] += dt_s * qd_[i];
  }
  ++imu_samples_;  // one IMU sample per step
}

PlantOutput FirstOrderPlant::output() const {
  PlantOutput o;
  o.q_rad = q_;
  o.tau_Nm = tau_;
  o.acc_mps2 = {0.0, 0.0, p_.g_mps2};
  o.gyro_radps = {0.0, 0.0, (qd_[0] + qd_[1] + qd_[2]) / 3.0};
  o.imu_samples = imu_samples_;
  return o;
}

}  // namespace reflex::ethercat::emu
