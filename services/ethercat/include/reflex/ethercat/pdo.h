// Process data of the bench's slaves: little-endian packing of the drive's RxPDO 0x1703 /
// TxPDO 0x1B03 and the IMU's TxPDO 0x1A00 at offsets computed once from the hardware config,
// and the scaling between bus units (per mille of rated current, encoder increments) and SI
// units at the joint. Pure, fixed-size, no allocation: runs in the 1 kHz cycle.
#pragma once

#include <array>
#include <cstdint>
#include <cstring>

namespace reflex::ethercat {

// Little-endian access to a process image (EtherCAT is little-endian whatever the host is).
inline void put_u16(std::uint8_t* p, std::uint16_t v) { p[0] = v & 0xFF; p[1] = v >> 8; }
inline void put_i16(std::uint8_t* p, std::int16_t v) { put_u16(p, static_cast<std::uint16_t>(v)); }
inline void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = (v >> (8 * i)) & 0xFF;
}
inline void put_i32(std::uint8_t* p, std::int32_t v) { put_u32(p, static_cast<std::uint32_t>(v)); }
inline void put_f32(std::uint8_t* p, float v) {
  std::uint32_t u;
  std::memcpy(&u, &v, 4);
  put_u32(p, u);
}
inline std::uint16_t get_u16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] | (p[1] << 8)); }
inline std::int16_t get_i16(const std::uint8_t* p) { return static_cast<std::int16_t>(get_u16(p)); }
inline std::uint32_t get_u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
inline std::int32_t get_i32(const std::uint8_t* p) { return static_cast<std::int32_t>(get_u32(p)); }
inline float get_f32(const std::uint8_t* p) {
  const std::uint32_t u = get_u32(p);
  float v;
  std::memcpy(&v, &u, 4);
  return v;
}

// Byte offsets of the objects the master uses inside one slave's output/input image.
struct DriveLayout {
  int rx_bytes = 4;          // RxPDO (master -> drive)
  int tx_bytes = 8;          // TxPDO (drive -> master)
  int off_torque = 0;        // 0x6074:00 int16 torque/current setpoint, per mille
  int off_controlword = 2;   // 0x6040:00 uint16
  int off_position = 0;      // 0x6064:00 int32 position actual, increments
  int off_current = 4;       // 0x6077:00 int16 current/torque actual, per mille
  int off_statusword = 6;    // 0x6041:00 uint16
};

// The IMU's seven 32-bit entries: offsets of the sensor's x/y/z acceleration and rate (float32)
// and of the counter (uint32) in its input image.
struct ImuLayout {
  int tx_bytes = 28;
  std::array<int, 3> off_acc{0, 4, 8};
  std::array<int, 3> off_gyro{12, 16, 20};
  int off_counter = 24;
};

struct DriveOutputs {
  std::int16_t torque_permille = 0;
  std::uint16_t controlword = 0;
};
struct DriveInputs {
  std::int32_t position_increments = 0;
  std::int16_t current_permille = 0;
  std::uint16_t statusword = 0;
};
struct ImuInputs {
  std::array<float, 3> acc{};   // sensor axes, sensor units
  std::array<float, 3> gyro{};
  std::uint32_t counter = 0;
};

void pack(const DriveLayout& l, const DriveOutputs& o, std::uint8_t* rx);
DriveInputs unpack_drive(const DriveLayout& l, const std::uint8_t* tx);
ImuInputs unpack_imu(const ImuLayout& l, const std::uint8_t* tx);
// The slave side of the same images (the emulator uses these).
DriveOutputs unpack_drive_outputs(const DriveLayout& l, const std::uint8_t* rx);
void pack(const DriveLayout& l, const DriveInputs& in, std::uint8_t* tx);
void pack(const ImuLayout& l, const ImuInputs& in, std::uint8_t* tx);

// One drive's scaling between the bus and the joint (values from the drive's parameters):
// joint torque [Nm] = sign * permille / 1000 * rated_current_A * torque_constant_NmpA * gear_ratio
// joint angle [rad] = sign * 2 pi * increments / (increments_per_rev * gear_ratio) + offset_rad
// (increments_per_rev counts at the motor shaft; gear_ratio = motor turns per joint turn).
struct DriveScaling {
  double rated_current_A = 1.0;
  double torque_constant_NmpA = 1.0;
  double gear_ratio = 1.0;
  double increments_per_rev = 1048576.0;  // 2^20
  double sign = 1.0;                      // +1 or -1: joint direction against the motor's
  double position_offset_rad = 0.0;
  double torque_limit_Nm = 1.0;           // setpoints saturate here (and at the int16 range)

  // Joint torque of 1 per mille of rated current [Nm].
  double nm_per_permille() const { return rated_current_A * torque_constant_NmpA * gear_ratio / 1000.0; }
};

// Joint torque -> setpoint, rounded to the nearest per mille and saturated at +-torque_limit_Nm.
// A non-finite torque gives 0. `saturated` (optional) tells whether the limit cut it.
std::int16_t torque_to_permille(const DriveScaling& s, double tau_Nm, bool* saturated = nullptr);
double permille_to_torque(const DriveScaling& s, std::int16_t permille);
double increments_to_rad(const DriveScaling& s, std::int32_t increments);
// Inverse (the emulator's encoder): nearest increment, the int32 range wraps like the drive's.
std::int32_t rad_to_increments(const DriveScaling& s, double q_rad);

}  // namespace reflex::ethercat
