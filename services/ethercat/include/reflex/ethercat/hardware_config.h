// The EtherCAT bench as the master expects to find it (config/hardware/*.yaml): interface,
// cycle, slaves with their bus positions, identities and PDO layouts, each drive's scaling and
// limits, the IMU's entries, units and axis map, and the watchdog. Loaded and validated at
// start-up (errors throw config::ConfigError naming file, key, expected and actual); the cycle
// uses only the fixed-size layouts derived from it.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "reflex/ethercat/pdo.h"

namespace reflex::ethercat {

constexpr int kNumDrives = 3;  // one per active joint of the 3-RRR bench
constexpr int kMaxSlaves = kNumDrives + 1;  // the three drives and the IMU

struct Identity {
  std::uint32_t vendor = 0;
  std::uint32_t product = 0;
};

struct PdoEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t bits = 0;
};

struct PdoMapping {
  std::uint16_t index = 0;      // the PDO (e.g. 0x1703)
  int sync_manager = 0;         // the sync manager it is assigned to (e.g. 2)
  std::vector<PdoEntry> entries;
  int bytes() const;
};

struct DriveSlave {
  std::string name;
  int position = 0;   // 1-based position on the bus (counted from the master)
  int joint = 0;      // active joint index 0..2
  Identity identity;
  PdoMapping rx, tx;  // outputs (master -> drive), inputs
  DriveScaling scaling;
  double speed_limit_radps = 0.0;
  DriveLayout layout; // derived from rx/tx
};

struct ImuSlave {
  std::string name;
  int position = 0;
  Identity identity;
  PdoMapping tx;
  double acc_scale_mps2 = 1.0;   // m/s^2 per sensor unit (1 for m/s^2, 9.80665 for g)
  double gyro_scale_radps = 1.0; // rad/s per sensor unit (1 for rad/s, pi/180 for deg/s)
  // Platform-frame axis i = sign * sensor axis |axis[i]| - 1 (e.g. {+1, -2, -3}).
  std::array<int, 3> acc_axis{1, 2, 3};
  std::array<int, 3> gyro_axis{1, 2, 3};
  int counter_stall_cycles = 10; // counter unchanged this many cycles -> IMU fault
  // [ms] the board's transport delay: the sample that comes with frame k was measured this long
  // before it (a whole number of cycles; the paper: 3-4 ms). The backend stamps it k - delay.
  int delay_ms = 0;
  ImuLayout layout;              // derived from tx
};

struct HardwareConfig {
  std::string file;           // where it was read from (for messages)
  std::string interface;      // network interface of the EtherCAT port
  double cycle_time_s = 1e-3;
  double watchdog_s = 0.01;   // no valid exchange for this long -> drives quick stop
  // [frames] process-data frames lost in a row (no frame back) before the robot-side backend
  // stops the drives ([1, 1000]; the wall-time watchdog above stops them in any case).
  int max_lost_frames = 3;
  std::array<DriveSlave, kNumDrives> drives;  // by joint index
  ImuSlave imu;
  int slave_count() const { return kNumDrives + 1; }
};

// Reads and validates path. `sets` are `dotted.key=value` overrides (the house's --set).
HardwareConfig load_hardware(const std::string& path, const std::vector<std::string>& sets = {});

// The platform-frame IMU reading in SI units from the raw entries.
struct ImuSample {
  std::array<double, 3> acc_mps2{};
  std::array<double, 3> gyro_radps{};
  std::uint32_t counter = 0;
};
ImuSample scale_imu(const ImuSlave& imu, const ImuInputs& raw);

}  // namespace reflex::ethercat
