#include "reflex/ethercat/cia402.h"

namespace reflex::ethercat {

DriveState decode_statusword(std::uint16_t s) {
  // CiA 402: the states are told apart by bits 0-3 and 6 (mask 0x4F), and those with
  // voltage applied additionally by bit 5, quick stop (mask 0x6F).
  switch (s & 0x4F) {
    case 0x00: return DriveState::NotReadyToSwitchOn;
    case 0x40: return DriveState::SwitchOnDisabled;
    case 0x0F: return DriveState::FaultReactionActive;
    case 0x08: return DriveState::Fault;
    default: break;
  }
  switch (s & 0x6F) {
    case 0x21: return DriveState::ReadyToSwitchOn;
    case 0x23: return DriveState::SwitchedOn;
    case 0x27: return DriveState::OperationEnabled;
    case 0x07: return DriveState::QuickStopActive;
    default: break;
  }
  // Any other pattern is not a state of the standard (e.g. fault bit with switch-on-disabled):
  // treat it as a fault so that no torque is commanded.
  return (s & sw::kFault) ? DriveState::Fault : DriveState::NotReadyToSwitchOn;
}

const char* to_string(DriveState s) {
  switch (s) {
    case DriveState::NotReadyToSwitchOn: return "not ready to switch on";
    case DriveState::SwitchOnDisabled: return "switch on disabled";
    case DriveState::ReadyToSwitchOn: return "ready to switch on";
    case DriveState::SwitchedOn: return "switched on";
    case DriveState::OperationEnabled: return "operation enabled";
    case DriveState::QuickStopActive: return "quick stop active";
    case DriveState::FaultReactionActive: return "fault reaction active";
    case DriveState::Fault: return "fault";
  }
  return "?";
}

void DriveSequencer::request(DriveRequest r) {
  if (r == DriveRequest::Enable && request_ != DriveRequest::Enable) resets_ = 0;
  request_ = r;
}

std::uint16_t DriveSequencer::step(std::uint16_t statusword) {
  state_ = decode_statusword(statusword);
  if (since_reset_ < (1 << 30)) ++since_reset_;
  std::uint16_t out = cw::kDisableVoltage;
  switch (request_) {
    case DriveRequest::Disable:
      out = cw::kDisableVoltage;
      break;
    case DriveRequest::QuickStop:
      // From operation enabled the quick stop brakes the motor (transition 11); from the other
      // powered states it is transition 7/10 to switch on disabled. Held while it takes effect.
      out = cw::kQuickStop;
      break;
    case DriveRequest::Enable:
      switch (state_) {
        case DriveState::NotReadyToSwitchOn:
        case DriveState::FaultReactionActive:
          out = cw::kDisableVoltage;  // the drive moves on by itself
          break;
        case DriveState::Fault:
          // Rising edge of bit 7: high for one cycle after at least one low cycle.
          if ((last_cw_ & cw::kFaultReset) == 0 && resets_ < max_resets_ &&
              since_reset_ >= reset_interval_) {
            out = cw::kFaultReset;
            ++resets_;
            since_reset_ = 0;
          } else {
            out = cw::kDisableVoltage;
          }
          break;
        case DriveState::SwitchOnDisabled: out = cw::kShutdown; break;
        case DriveState::ReadyToSwitchOn: out = cw::kSwitchOn; break;
        case DriveState::SwitchedOn: out = cw::kEnableOperation; break;
        case DriveState::OperationEnabled: out = cw::kEnableOperation; break;
        case DriveState::QuickStopActive:
          out = cw::kDisableVoltage;  // transition 12: out of quick stop, then up again
          break;
      }
      break;
  }
  last_cw_ = out;
  return out;
}

}  // namespace reflex::ethercat
