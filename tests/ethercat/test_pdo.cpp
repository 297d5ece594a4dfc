// PDO packing and scaling against known answers (bytes written out by hand, little-endian).
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <vector>

#include "reflex/ethercat/pdo.h"

using namespace reflex::ethercat;

TEST_CASE("drive RxPDO 0x1703: 0x6074 int16 then 0x6040 uint16, little-endian") {
  DriveLayout l;
  std::uint8_t rx[4] = {0xAA, 0xAA, 0xAA, 0xAA};
  pack(l, DriveOutputs{-1000, 0x000F}, rx);
  const std::vector<std::uint8_t> want = {0x18, 0xFC, 0x0F, 0x00};
  CHECK(std::vector<std::uint8_t>(rx, rx + 4) == want);
  const DriveOutputs back = unpack_drive_outputs(l, rx);
  CHECK(back.torque_permille == -1000);
  CHECK(back.controlword == 0x000F);
}

TEST_CASE("drive TxPDO 0x1B03: 0x6064 int32, 0x6077 int16, 0x6041 uint16") {
  DriveLayout l;
  const std::uint8_t tx[8] = {0x78, 0x56, 0x34, 0x12, 0xFE, 0xFF, 0x37, 0x02};
  const DriveInputs in = unpack_drive(l, tx);
  CHECK(in.position_increments == 0x12345678);
  CHECK(in.current_permille == -2);
  CHECK(in.statusword == 0x0237);
  const std::uint8_t neg[8] = {0x00, 0x00, 0x00, 0x80, 0x00, 0x80, 0xFF, 0xFF};
  const DriveInputs n = unpack_drive(l, neg);
  CHECK(n.position_increments == std::numeric_limits<std::int32_t>::min());
  CHECK(n.current_permille == -32768);
  CHECK(n.statusword == 0xFFFF);
  std::uint8_t out[8] = {};
  pack(l, in, out);
  CHECK(std::vector<std::uint8_t>(out, out + 8) == std::vector<std::uint8_t>(tx, tx + 8));
}

TEST_CASE("a reordered layout puts each object at its own offset") {
  DriveLayout l;
  l.off_controlword = 0;
  l.off_torque = 2;
  std::uint8_t rx[4] = {};
  pack(l, DriveOutputs{0x0102, 0x0006}, rx);
  const std::vector<std::uint8_t> want = {0x06, 0x00, 0x02, 0x01};
  CHECK(std::vector<std::uint8_t>(rx, rx + 4) == want);
}

TEST_CASE("IMU TxPDO 0x1A00: six float32 and a uint32 counter") {
  ImuLayout l;
  const std::uint8_t tx[28] = {
      0xC3, 0xF5, 0x1C, 0x41,  // 9.81f (0x411CF5C3)
      0x00, 0x00, 0x80, 0x3F,  // 1.0f
      0x00, 0x00, 0x00, 0xBF,  // -0.5f
      0x00, 0x00, 0x00, 0x00,  // 0
      0x00, 0x00, 0x20, 0x41,  // 10.0f
      0x00, 0x00, 0x80, 0xBF,  // -1.0f
      0xEF, 0xBE, 0xAD, 0xDE}; // 0xDEADBEEF
  const ImuInputs in = unpack_imu(l, tx);
  CHECK(in.acc[0] == 9.81f);
  CHECK(in.acc[1] == 1.0f);
  CHECK(in.acc[2] == -0.5f);
  CHECK(in.gyro[0] == 0.0f);
  CHECK(in.gyro[1] == 10.0f);
  CHECK(in.gyro[2] == -1.0f);
  CHECK(in.counter == 0xDEADBEEFu);
  std::uint8_t out[28] = {};
  pack(l, in, out);
  CHECK(std::vector<std::uint8_t>(out, out + 28) == std::vector<std::uint8_t>(tx, tx + 28));
}

TEST_CASE("torque <-> per mille through rated current, torque constant and gear ratio") {
  DriveScaling s;
  s.rated_current_A = 3.0;
  s.torque_constant_NmpA = 0.5;
  s.gear_ratio = 10.0;
  s.torque_limit_Nm = 40.0;
  CHECK(s.nm_per_permille() == Approx(0.015));
  bool sat = true;
  CHECK(torque_to_permille(s, 1.5, &sat) == 100);
  CHECK_FALSE(sat);
  CHECK(torque_to_permille(s, -1.5) == -100);
  CHECK(torque_to_permille(s, 0.0076) == 1);   // 0.507 pm rounds up
  CHECK(torque_to_permille(s, -0.0074) == 0);  // -0.493 pm rounds to 0
  CHECK(permille_to_torque(s, 100) == Approx(1.5));
  CHECK(permille_to_torque(s, -1000) == Approx(-15.0));
  // Saturation at the configured limit: 40 Nm / 0.015 = 2666.7 -> 2667.
  CHECK(torque_to_permille(s, 100.0, &sat) == 2667);
  CHECK(sat);
  CHECK(torque_to_permille(s, -1e9, &sat) == -2667);
  CHECK(sat);
  CHECK(torque_to_permille(s, std::nan("")) == 0);
  CHECK(torque_to_permille(s, std::numeric_limits<double>::infinity()) == 0);
  // Sign: the joint turns against the motor.
  s.sign = -1.0;
  CHECK(torque_to_permille(s, 1.5) == -100);
  CHECK(permille_to_torque(s, -100) == Approx(1.5));
  // The int16 range bounds it too when the limit is above it.
  s.sign = 1.0;
  s.torque_limit_Nm = 1e6;
  CHECK(torque_to_permille(s, 1e6, &sat) == 32767);
  CHECK(sat);
}

TEST_CASE("increments <-> rad through increments per revolution, gear ratio, sign and offset") {
  DriveScaling s;
  s.increments_per_rev = 1048576.0;  // 2^20
  s.gear_ratio = 10.0;
  CHECK(increments_to_rad(s, 2621440) == Approx(M_PI / 2).epsilon(1e-12));  // a quarter joint turn
  CHECK(increments_to_rad(s, -10485760) == Approx(-2 * M_PI).epsilon(1e-12));
  s.sign = -1.0;
  s.position_offset_rad = 0.1;
  CHECK(increments_to_rad(s, 2621440) == Approx(0.1 - M_PI / 2).epsilon(1e-12));
  CHECK(increments_to_rad(s, 0) == Approx(0.1));
  for (double q : {-2.0, -0.3, 0.0, 0.1, 1.234567, 3.0}) {
    const std::int32_t inc = rad_to_increments(s, q);
    CHECK(std::abs(increments_to_rad(s, inc) - q) <= M_PI / (1048576.0 * 10.0));  // half an increment
  }
  CHECK(rad_to_increments(s, 0.1 - M_PI / 2) == 2621440);
  // The 32-bit counter wraps like the drive's.
  s.sign = 1.0;
  s.position_offset_rad = 0.0;
  s.gear_ratio = 1.0;
  const double q_max = 2 * M_PI * 2147483647.0 / 1048576.0;
  CHECK(rad_to_increments(s, q_max) == 2147483647);
  CHECK(rad_to_increments(s, q_max + 2 * M_PI / 1048576.0) == std::numeric_limits<std::int32_t>::min());
}
