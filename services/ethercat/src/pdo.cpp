#include "reflex/ethercat/pdo.h"

#include <cmath>

namespace reflex::ethercat {

void pack(const DriveLayout& l, const DriveOutputs& o, std::uint8_t* rx) {
  put_i16(rx + l.off_torque, o.torque_permille);
  put_u16(rx + l.off_controlword, o.controlword);
}

DriveInputs unpack_drive(const DriveLayout& l, const std::uint8_t* tx) {
  DriveInputs in;
  in.position_increments = get_i32(tx + l.off_position);
  in.current_permille = get_i16(tx + l.off_current);
  in.statusword = get_u16(tx + l.off_statusword);
  return in;
}

ImuInputs unpack_imu(const ImuLayout& l, const std::uint8_t* tx) {
  ImuInputs in;
  for (int i = 0; i < 3; ++i) {
    in.acc[i] = get_f32(tx + l.off_acc[i]);
    in.gyro[i] = get_f32(tx + l.off_gyro[i]);
  }
  in.counter = get_u32(tx + l.off_counter);
  return in;
}

DriveOutputs unpack_drive_outputs(const DriveLayout& l, const std::uint8_t* rx) {
  DriveOutputs o;
  o.torque_permille = get_i16(rx + l.off_torque);
  o.controlword = get_u16(rx + l.off_controlword);
  return o;
}

void pack(const DriveLayout& l, const DriveInputs& in, std::uint8_t* tx) {
  put_i32(tx + l.off_position, in.position_increments);
  put_i16(tx + l.off_current, in.current_permille);
  put_u16(tx + l.off_statusword, in.statusword);
}

void pack(const ImuLayout& l, const ImuInputs& in, std::uint8_t* tx) {
  for (int i = 0; i < 3; ++i) {
    put_f32(tx + l.off_acc[i], in.acc[i]);
    put_f32(tx + l.off_gyro[i], in.gyro[i]);
  }
  put_u32(tx + l.off_counter, in.counter);
}

std::int16_t torque_to_permille(const DriveScaling& s, double tau_Nm, bool* saturated) {
  bool sat = false;
  double tau = std::isfinite(tau_Nm) ? tau_Nm : 0.0;
  if (tau > s.torque_limit_Nm) { tau = s.torque_limit_Nm; sat = true; }
  if (tau < -s.torque_limit_Nm) { tau = -s.torque_limit_Nm; sat = true; }
  double pm = std::round(s.sign * tau / s.nm_per_permille());
  if (pm > 32767.0) { pm = 32767.0; sat = true; }
  if (pm < -32767.0) { pm = -32767.0; sat = true; }
  if (saturated) *saturated = sat;
  return static_cast<std::int16_t>(pm);
}

double permille_to_torque(const DriveScaling& s, std::int16_t permille) {
  return s.sign * static_cast<double>(permille) * s.nm_per_permille();
}

double increments_to_rad(const DriveScaling& s, std::int32_t increments) {
  return s.sign * 2.0 * M_PI * static_cast<double>(increments) / (s.increments_per_rev * s.gear_ratio) +
         s.position_offset_rad;
}

std::int32_t rad_to_increments(const DriveScaling& s, double q_rad) {
  const double inc = std::round(s.sign * (q_rad - s.position_offset_rad) *
                                s.increments_per_rev * s.gear_ratio / (2.0 * M_PI));
  // Two's-complement wrap, as the drive's 32-bit position counter does.
  const double m = std::fmod(inc, 4294967296.0);
  const long long w = static_cast<long long>(m < 0 ? m + 4294967296.0 : m);
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(w));
}

}  // namespace reflex::ethercat
