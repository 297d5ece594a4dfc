// The bench's EtherCAT master on SOEM: brings the bus up to OP as the hardware config describes
// it (identities checked before anything is configured, the drives' PDO assignment written over
// CoE in PRE-OP, the mapped sizes checked against the config), then exchanges process data once
// per cycle. start() throws MasterError with a message naming what differs; the cycle neither
// allocates nor throws.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "reflex/ethercat/cia402.h"
#include "reflex/ethercat/hardware_config.h"
#include "reflex/ethercat/identity.h"
#include "reflex/ethercat/pdo.h"

namespace reflex::ethercat {

class MasterError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One cycle's raw exchange.
struct BusInputs {
  int wkc = -1;  // working counter of the process data frame (-1: no frame came back)
  std::array<DriveInputs, kNumDrives> drives{};
  ImuInputs imu{};
};

// One cycle at the joints, in SI units.
struct JointSample {
  bool ok = false;                       // frame back with the expected working counter
  int wkc = -1;
  std::array<double, kNumDrives> q_rad{};
  std::array<double, kNumDrives> tau_measured_Nm{};
  std::array<DriveState, kNumDrives> state{};
  std::array<bool, kNumDrives> saturated{};
  bool torque_enabled = false;           // every drive in operation enabled
  ImuSample imu{};
  bool imu_fresh = false;                // the counter moved since the last cycle
  bool imu_stalled = false;              // unchanged for imu.counter_stall_cycles cycles
  // Latched until the next request(Enable); each one has requested a quick stop of all drives.
  bool watchdog_expired = false;         // no valid exchange for bus.watchdog_ms
  std::array<bool, kNumDrives> overspeed{};  // |dq/dt| over the drive's limits.speed_radps
};

class Master {
 public:
  explicit Master(HardwareConfig cfg);
  ~Master();
  Master(const Master&) = delete;
  Master& operator=(const Master&) = delete;

  // Opens cfg.interface (or `interface` when not empty) and brings every slave to OP.
  void start(const std::string& interface = "");
  // Back to INIT and the socket closed (also done by the destructor).
  void stop();

  // Raw process data: pack the outputs, one frame out and back, unpack.
  BusInputs exchange(const std::array<DriveOutputs, kNumDrives>& out);
  // Joint level: the CiA 402 sequencers' controlwords, the torques scaled and saturated
  // (0 unless the drive is in operation enabled), positions and IMU scaled.
  JointSample cycle(const std::array<double, kNumDrives>& tau_Nm);
  // For all drives (Enable after start, QuickStop to stop). Enable clears the latched
  // watchdog and overspeed stops.
  void request(DriveRequest r);

  const std::vector<FoundSlave>& found() const { return found_; }
  int expected_wkc() const { return expected_wkc_; }
  const HardwareConfig& config() const { return cfg_; }

  struct Impl;  // SOEM's context (defined in master.cpp)

 private:
  std::unique_ptr<Impl> impl_;
  HardwareConfig cfg_;
  std::vector<FoundSlave> found_;
  int expected_wkc_ = 0;
  std::array<DriveSequencer, kNumDrives> seq_;
  std::array<std::uint16_t, kNumDrives> cw_{};
  std::uint32_t last_counter_ = 0;
  int counter_same_ = 0;
  bool have_counter_ = false;
  bool running_ = false;
  double last_good_s_ = 0.0;  // CLOCK_MONOTONIC of the last exchange with the expected wkc
  bool watchdog_ = false;
  std::array<bool, kNumDrives> overspeed_{};
  std::array<double, kNumDrives> q_prev_{};
  bool have_q_ = false;
};

}  // namespace reflex::ethercat
