// CiA 402 statusword decoding and the master's controlword sequence, against a drive model
// that implements the standard's transitions independently (table 29/30 of IEC 61800-7-201).
#include <catch2/catch.hpp>

#include "reflex/ethercat/cia402.h"

using namespace reflex::ethercat;

namespace {
// A minimal slave-side CiA 402 machine: the drive's reaction to a controlword.
struct Drive {
  DriveState s = DriveState::SwitchOnDisabled;
  std::uint16_t prev_cw = 0;
  bool fault_persists = false;
  int quick_stop_cycles = 0;
  std::uint16_t statusword() const {
    switch (s) {
      case DriveState::NotReadyToSwitchOn: return 0x0000;
      case DriveState::SwitchOnDisabled: return 0x0250;
      case DriveState::ReadyToSwitchOn: return 0x0231;
      case DriveState::SwitchedOn: return 0x0233;
      case DriveState::OperationEnabled: return 0x0237;
      case DriveState::QuickStopActive: return 0x0217;
      case DriveState::FaultReactionActive: return 0x021F;
      case DriveState::Fault: return 0x0218;
    }
    return 0;
  }
  void apply(std::uint16_t cw) {
    const bool reset_edge = (cw & 0x80) && !(prev_cw & 0x80);
    prev_cw = cw;
    const std::uint16_t c = cw & 0x8F;
    const bool disable_voltage = (c & 0x02) == 0;
    const bool quick_stop = (c & 0x06) == 0x02;
    switch (s) {
      case DriveState::Fault:
        if (reset_edge && !fault_persists) s = DriveState::SwitchOnDisabled;
        return;
      case DriveState::FaultReactionActive: s = DriveState::Fault; return;
      case DriveState::NotReadyToSwitchOn: s = DriveState::SwitchOnDisabled; return;
      default: break;
    }
    if (c & 0x80) return;  // fault reset outside fault: no state change
    switch (s) {
      case DriveState::SwitchOnDisabled:
        if ((c & 0x87) == 0x06) s = DriveState::ReadyToSwitchOn;
        break;
      case DriveState::ReadyToSwitchOn:
        if (disable_voltage || quick_stop) s = DriveState::SwitchOnDisabled;
        else if ((c & 0x07) == 0x07) s = DriveState::SwitchedOn;
        break;
      case DriveState::SwitchedOn:
        if (disable_voltage || quick_stop) s = DriveState::SwitchOnDisabled;
        else if ((c & 0x07) == 0x06) s = DriveState::ReadyToSwitchOn;
        else if ((c & 0x0F) == 0x0F) s = DriveState::OperationEnabled;
        break;
      case DriveState::OperationEnabled:
        if (disable_voltage) s = DriveState::SwitchOnDisabled;
        else if (quick_stop) { s = DriveState::QuickStopActive; quick_stop_cycles = 0; }
        else if ((c & 0x0F) == 0x07) s = DriveState::SwitchedOn;
        else if ((c & 0x07) == 0x06) s = DriveState::ReadyToSwitchOn;
        break;
      case DriveState::QuickStopActive:
        if (disable_voltage) s = DriveState::SwitchOnDisabled;
        else if (++quick_stop_cycles >= 3) s = DriveState::SwitchOnDisabled;  // stopped
        break;
      default: break;
    }
  }
};

int run_until(DriveSequencer& seq, Drive& d, DriveState target, int max_cycles) {
  for (int k = 0; k < max_cycles; ++k) {
    if (d.s == target && seq.state() == target) return k;
    d.apply(seq.step(d.statusword()));
  }
  return -1;
}
}  // namespace

TEST_CASE("statusword decoding: every CiA 402 state, with the don't-care bits set or clear") {
  struct Case { std::uint16_t sw; DriveState s; };
  const Case cases[] = {
      {0x0000, DriveState::NotReadyToSwitchOn}, {0x0010, DriveState::NotReadyToSwitchOn},
      {0x0040, DriveState::SwitchOnDisabled},   {0x0250, DriveState::SwitchOnDisabled},
      {0x0060, DriveState::SwitchOnDisabled},   // bit 5 is don't-care here
      {0x0021, DriveState::ReadyToSwitchOn},    {0x0231, DriveState::ReadyToSwitchOn},
      {0x0023, DriveState::SwitchedOn},         {0x0233, DriveState::SwitchedOn},
      {0x0027, DriveState::OperationEnabled},   {0x0637, DriveState::OperationEnabled},
      {0x0007, DriveState::QuickStopActive},    {0x0217, DriveState::QuickStopActive},
      {0x000F, DriveState::FaultReactionActive},{0x002F, DriveState::FaultReactionActive},
      {0x0008, DriveState::Fault},              {0x0028, DriveState::Fault}, {0x0218, DriveState::Fault},
  };
  for (const auto& c : cases) {
    INFO("statusword 0x" << std::hex << c.sw);
    CHECK(decode_statusword(c.sw) == c.s);
  }
  // Not a state of the standard: fault bit with switch-on-disabled -> treated as fault.
  CHECK(decode_statusword(0x0048) == DriveState::Fault);
  CHECK(std::string(to_string(DriveState::OperationEnabled)) == "operation enabled");
}

TEST_CASE("enable: switch on disabled -> shutdown 0x0006 -> switch on 0x0007 -> enable operation 0x000F") {
  DriveSequencer seq;
  seq.request(DriveRequest::Enable);
  CHECK(seq.step(0x0250) == 0x0006);
  CHECK(seq.state() == DriveState::SwitchOnDisabled);
  CHECK_FALSE(seq.torque_allowed());
  CHECK(seq.step(0x0231) == 0x0007);
  CHECK(seq.step(0x0233) == 0x000F);
  CHECK_FALSE(seq.torque_allowed());
  CHECK(seq.step(0x0237) == 0x000F);
  CHECK(seq.torque_allowed());
  // Not ready to switch on / fault reaction: wait with 0.
  CHECK(seq.step(0x0000) == 0x0000);
  CHECK(seq.step(0x000F) == 0x0000);
  CHECK_FALSE(seq.torque_allowed());
}

TEST_CASE("enable against the drive model reaches operation enabled in 3 commands") {
  Drive d;
  DriveSequencer seq;
  seq.request(DriveRequest::Enable);
  CHECK(run_until(seq, d, DriveState::OperationEnabled, 20) == 4);  // 3 commands + the reading
  CHECK(seq.torque_allowed());
}

TEST_CASE("fault reset: one 0x0080 edge, then up to operation enabled") {
  Drive d;
  d.s = DriveState::Fault;
  d.prev_cw = 0;
  DriveSequencer seq(3, 10);
  seq.request(DriveRequest::Enable);
  CHECK(seq.step(d.statusword()) == 0x0080);
  CHECK(seq.fault_resets() == 1);
  d.apply(0x0080);
  CHECK(d.s == DriveState::SwitchOnDisabled);
  CHECK(run_until(seq, d, DriveState::OperationEnabled, 20) > 0);
  CHECK(seq.fault_resets() == 1);
}

TEST_CASE("fault reset: the bit goes low between edges, at most max_fault_resets, then gave_up") {
  Drive d;
  d.s = DriveState::Fault;
  d.fault_persists = true;
  DriveSequencer seq(3, 10);
  seq.request(DriveRequest::Enable);
  int highs = 0;
  std::uint16_t prev = 0;
  for (int k = 0; k < 200; ++k) {
    const std::uint16_t c = seq.step(d.statusword());
    if ((c & 0x80) && !(prev & 0x80)) ++highs;
    CHECK_FALSE(((c & 0x80) && (prev & 0x80)));  // never high two cycles running
    prev = c;
    d.apply(c);
  }
  CHECK(highs == 3);
  CHECK(seq.gave_up());
  CHECK_FALSE(seq.torque_allowed());
  // A new enable request gives three more.
  seq.request(DriveRequest::Disable);
  seq.request(DriveRequest::Enable);
  CHECK(seq.fault_resets() == 0);
  CHECK(seq.step(d.statusword()) == 0x0080);
}

TEST_CASE("fault while enabled: torque withdrawn at once, reset, back to operation enabled") {
  Drive d;
  DriveSequencer seq;
  seq.request(DriveRequest::Enable);
  REQUIRE(run_until(seq, d, DriveState::OperationEnabled, 20) > 0);
  d.s = DriveState::FaultReactionActive;
  CHECK(seq.step(d.statusword()) == 0x0000);
  CHECK_FALSE(seq.torque_allowed());
  d.apply(0);
  CHECK(d.s == DriveState::Fault);
  CHECK(run_until(seq, d, DriveState::OperationEnabled, 40) > 0);
  CHECK(seq.fault_resets() == 1);
}

TEST_CASE("quick stop from operation enabled: 0x0002, quick stop active, then switch on disabled") {
  Drive d;
  DriveSequencer seq;
  seq.request(DriveRequest::Enable);
  REQUIRE(run_until(seq, d, DriveState::OperationEnabled, 20) > 0);
  seq.request(DriveRequest::QuickStop);
  CHECK(seq.step(d.statusword()) == 0x0002);
  CHECK_FALSE(seq.torque_allowed());
  d.apply(0x0002);
  CHECK(d.s == DriveState::QuickStopActive);
  CHECK(run_until(seq, d, DriveState::SwitchOnDisabled, 10) > 0);
  // Re-enable from quick stop active goes through disable voltage.
  d.s = DriveState::QuickStopActive;
  seq.request(DriveRequest::Enable);
  CHECK(seq.step(d.statusword()) == 0x0000);
  CHECK(run_until(seq, d, DriveState::OperationEnabled, 20) > 0);
}

TEST_CASE("disable: 0x0000 from every powered state goes to switch on disabled; a fault stays") {
  for (DriveState start : {DriveState::ReadyToSwitchOn, DriveState::SwitchedOn, DriveState::OperationEnabled,
                           DriveState::QuickStopActive}) {
    Drive d;
    d.s = start;
    DriveSequencer seq;
    seq.request(DriveRequest::Disable);
    const std::uint16_t c = seq.step(d.statusword());
    CHECK(c == 0x0000);
    d.apply(c);
    CHECK(d.s == DriveState::SwitchOnDisabled);
  }
  Drive d;
  d.s = DriveState::Fault;
  DriveSequencer seq;
  seq.request(DriveRequest::Disable);
  for (int k = 0; k < 20; ++k) d.apply(seq.step(d.statusword()));
  CHECK(d.s == DriveState::Fault);
  CHECK(seq.fault_resets() == 0);
}
