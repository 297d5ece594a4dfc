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

// [us] how long one exchange waits for its frame (SOEM's EC_TIMEOUTRET): the emulator's answer
// on the loaded 2-core machine takes up to ~2 ms at worst (docs/ethercat.md, "Benchmark").
inline constexpr int kReceiveTimeout_us = 2000;

// AL state of one slave as its ESC reports it (0x0130 AL status, 0x0134 AL status code).
struct AlStatus {
  std::uint16_t status = 0;  // state in bits 0-3, error flag bit 4
  std::uint16_t code = 0;
  bool answered = false;     // the register read came back with working counter 1
  bool op() const { return answered && (status & 0x1F) == 0x08; }
};

// One cycle's raw exchange.
struct BusInputs {
  int wkc = -1;  // working counter of the process data (LRW) datagram (-1: no frame came back)
  std::array<DriveInputs, kNumDrives> drives{};
  ImuInputs imu{};
  // Every slave's AL status, read in the same frame (FPRD 0x0130, 6 bytes, one per slave): a
  // slave that falls back to SAFE-OP keeps the working counter full (it still takes outputs
  // into its sync manager), so only this tells. Index: bus position - 1.
  std::array<AlStatus, kMaxSlaves> al{};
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
  // The first slave (in bus order) not in OP or with the AL error flag (0: all in OP), with its
  // AL status and code as read in this frame. Not set for a lost frame.
  int al_position = 0;
  AlStatus al{};
  bool imu_fresh = false;                // the counter moved since the last cycle
  bool imu_stalled = false;              // unchanged for imu.counter_stall_cycles cycles
  // Latched until the next request(Enable); each one has requested a quick stop of all drives.
  bool watchdog_expired = false;         // no valid exchange for bus.watchdog_ms
  std::array<bool, kNumDrives> overspeed{};  // |dq/dt| over the drive's limits.speed_radps
  // This cycle's position step beyond limits.speed_radps x cycle (not latched): an overspeed or
  // an implausible encoder value (a glitch); step_rad is the step [rad].
  std::array<bool, kNumDrives> step_exceeded{};
  std::array<double, kNumDrives> step_rad{};
};

// "INIT", "PRE-OP", "BOOT", "SAFE-OP", "OP" or "unknown" for AL status bits 0-3 (static text).
const char* al_state_text(std::uint16_t status);
// The AL status code's meaning (ETG.1000.6; static text, from SOEM's table).
const char* al_code_text(std::uint16_t code);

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
