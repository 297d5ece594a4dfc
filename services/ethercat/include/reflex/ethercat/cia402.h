// CiA 402 (IEC 61800-7-201) drive state machine, master side: decodes the statusword (0x6041)
// and chooses the controlword (0x6040) that moves the drive towards the requested state, one
// step per cycle. Pure, fixed-size, no allocation: runs in the 1 kHz cycle.
#pragma once

#include <cstdint>

namespace reflex::ethercat {

enum class DriveState : std::uint8_t {
  NotReadyToSwitchOn,
  SwitchOnDisabled,
  ReadyToSwitchOn,
  SwitchedOn,
  OperationEnabled,
  QuickStopActive,
  FaultReactionActive,
  Fault,
};

// Statusword bits (CiA 402).
namespace sw {
constexpr std::uint16_t kReadyToSwitchOn = 1u << 0;
constexpr std::uint16_t kSwitchedOn = 1u << 1;
constexpr std::uint16_t kOperationEnabled = 1u << 2;
constexpr std::uint16_t kFault = 1u << 3;
constexpr std::uint16_t kVoltageEnabled = 1u << 4;
constexpr std::uint16_t kQuickStop = 1u << 5;  // 0 = quick stop active
constexpr std::uint16_t kSwitchOnDisabled = 1u << 6;
constexpr std::uint16_t kWarning = 1u << 7;
constexpr std::uint16_t kRemote = 1u << 9;
constexpr std::uint16_t kTargetReached = 1u << 10;
}  // namespace sw

// Controlword commands (CiA 402; bits 0 switch on, 1 enable voltage, 2 quick stop (active low),
// 3 enable operation, 7 fault reset on its rising edge).
namespace cw {
constexpr std::uint16_t kDisableVoltage = 0x0000;
constexpr std::uint16_t kQuickStop = 0x0002;
constexpr std::uint16_t kShutdown = 0x0006;
constexpr std::uint16_t kSwitchOn = 0x0007;
constexpr std::uint16_t kDisableOperation = 0x0007;
constexpr std::uint16_t kEnableOperation = 0x000F;
constexpr std::uint16_t kFaultReset = 0x0080;
}  // namespace cw

// The state the statusword shows (bits 0-3, 5, 6; the masks of CiA 402 table 30).
DriveState decode_statusword(std::uint16_t statusword);
const char* to_string(DriveState s);

// What the master wants of one drive.
enum class DriveRequest : std::uint8_t {
  Disable,    // disable voltage: to switch on disabled (a fault stays a fault)
  Enable,     // to operation enabled, resetting a fault on the way
  QuickStop,  // quick stop from operation enabled (the drive brakes), else disable voltage
};

// Sequencer for one drive. step() takes this cycle's statusword and returns the controlword to
// send. A fault is reset by a 0x0080 edge (one cycle high, then low) at most every
// `reset_interval` cycles, and at most `max_fault_resets` times per enable request, so a drive
// whose fault does not clear is not hammered; torque_allowed() is true only in operation enabled.
class DriveSequencer {
 public:
  explicit DriveSequencer(int max_fault_resets = 3, int reset_interval_cycles = 10)
      : max_resets_(max_fault_resets), reset_interval_(reset_interval_cycles) {}

  void request(DriveRequest r);
  DriveRequest requested() const { return request_; }
  std::uint16_t step(std::uint16_t statusword);

  DriveState state() const { return state_; }
  bool torque_allowed() const { return state_ == DriveState::OperationEnabled && request_ == DriveRequest::Enable; }
  int fault_resets() const { return resets_; }
  // True once the fault resets of this enable request are used up and the drive still faults.
  bool gave_up() const { return state_ == DriveState::Fault && resets_ >= max_resets_ && since_reset_ >= reset_interval_; }
  std::uint16_t last_controlword() const { return last_cw_; }

 private:
  int max_resets_;
  int reset_interval_;
  DriveRequest request_ = DriveRequest::Disable;
  DriveState state_ = DriveState::NotReadyToSwitchOn;
  std::uint16_t last_cw_ = cw::kDisableVoltage;
  int resets_ = 0;
  int since_reset_ = 1 << 30;
};

}  // namespace reflex::ethercat
