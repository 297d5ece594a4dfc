// The emulated bus's physical side: what the drives drive and the IMU senses. The emulator
// hands the plant the joint torques of one cycle and reads back joint positions, motor currents
// and the IMU sample; a MuJoCo-backed plant can replace the simple one behind this interface.
#pragma once

#include <array>
#include <cstdint>

namespace reflex::ethercat::emu {

struct PlantInput {
  std::array<double, 3> tau_Nm{};          // joint torque each drive applies (0 when disabled)
  std::array<bool, 3> enabled{};           // drive in operation enabled
};

struct PlantOutput {
  std::array<double, 3> q_rad{};           // joint angles
  std::array<double, 3> tau_Nm{};          // torque the drives actually produce (measured current)
  std::array<double, 3> acc_mps2{};        // IMU, sensor frame, gravity included
  std::array<double, 3> gyro_radps{};
  // IMU samples the sensor has handed to the board so far (the board's counter): it does not
  // move for a sample that never reached the board (sim.faults.imu_drop_*).
  std::uint32_t imu_samples = 0;
};

class Plant {
 public:
  virtual ~Plant() = default;
  virtual void step(double dt_s, const PlantInput& in) = 0;
  virtual PlantOutput output() const = 0;
};

// Three independent joints, J q'' = tau - b q', with a first-order current loop
// (time constant tau_i_s) between the setpoint and the produced torque. The IMU sees gravity
// (+g along the sensor z axis at rest) and the platform rate is the mean joint rate: a stand-in
// until the MuJoCo bench is coupled.
class FirstOrderPlant : public Plant {
 public:
  struct Params {
    double inertia_kgm2 = 0.5;
    double damping_Nms = 0.2;
    double current_loop_s = 0.5e-3;
    double g_mps2 = 9.81;
    std::array<double, 3> q0_rad{0.436, 0.436, 0.436};  // ~25 deg, the bench's home
  };
  FirstOrderPlant() : FirstOrderPlant(Params{}) {}
  explicit FirstOrderPlant(const Params& p);
  void step(double dt_s, const PlantInput& in) override;
  PlantOutput output() const override;

 private:
  Params p_;
  std::array<double, 3> q_{}, qd_{}, qdd_{}, tau_{};
  std::uint32_t imu_samples_ = 0;
};

}  // namespace reflex::ethercat::emu
