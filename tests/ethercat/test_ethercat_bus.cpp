// End to end over real frames: each case makes its own network namespace and veth pair, starts
// reflex-ethercat-emu on one end and brings the SOEM master up on the other (identities,
// CoE PDO assignment, SAFE-OP, OP), then runs cycles. Skipped (with the reason) only where
// network namespaces or raw sockets are not permitted.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include <sys/socket.h>
#include <sys/un.h>

#include "bus_fixture.h"
#include "master.h"

using namespace reflex::ethercat;
using Catch::Matchers::Contains;

namespace {
const std::string kBench = std::string(REFLEX_SOURCE_DIR) + "/config/hardware/imes_bench.yaml";
const std::string kEmu = std::string(REFLEX_BIN_DIR) + "/reflex-ethercat-emu";

using testing::make_bus_namespace;

struct Emulator : testing::EmulatorProcess {
  explicit Emulator(const std::vector<std::string>& extra) : EmulatorProcess(kEmu, kBench, extra) {}
};

#define REQUIRE_BUS_NAMESPACE()                                           \
  do {                                                                    \
    const std::string why = make_bus_namespace();                         \
    if (!why.empty()) { WARN("skipped: " << why); return; }               \
  } while (0)

std::array<double, kNumDrives> all(double v) { return {v, v, v}; }

// The emulator with its arguments and the master on the other end, brought up to OP, with the
// drives asked to enable unless told otherwise (the cases' common start).
struct Bus {
  Emulator emu;
  Master m;
  explicit Bus(const std::vector<std::string>& emu_args, bool enable = true)
      : emu(emu_args), m(load_hardware(kBench)) {
    m.start("ecm0");
    if (enable) m.request(DriveRequest::Enable);
  }
};
}  // namespace

TEST_CASE("the master brings the emulated bench up to OP and exchanges process data") {
  REQUIRE_BUS_NAMESPACE();
  Emulator emu({});
  const HardwareConfig cfg = load_hardware(kBench);
  Master m(cfg);
  m.start("ecm0");
  // Identities as read from the slaves' SII.
  REQUIRE(m.found().size() == 4);
  for (int i = 0; i < 3; ++i) {
    CHECK(m.found()[i].identity.vendor == 0x6Au);
    CHECK(m.found()[i].identity.product == 0x03000600u);
    CHECK(m.found()[i].name == "S300/S400/S600/S700");
  }
  CHECK(m.found()[3].identity.vendor == 1946u);
  CHECK(m.found()[3].identity.product == 0x1234ABCDu);
  CHECK(m.found()[3].name == "imu to ethercat");
  // Three drives with outputs and inputs (3 each: read 1 + write 2), the IMU's inputs (1).
  CHECK(m.expected_wkc() == 10);

  // Drives disabled: no torque, positions at the plant's start (~25 deg), IMU at rest.
  JointSample s = m.cycle(all(1.0));
  REQUIRE(s.ok);
  CHECK(s.wkc == 10);
  for (int j = 0; j < 3; ++j) CHECK(s.q_rad[j] == Approx(0.436).margin(2 * M_PI / 1048576));
  const double q0 = s.q_rad[0];
  CHECK(s.imu.acc_mps2[2] == Approx(9.81).epsilon(1e-6));
  const std::uint32_t c0 = s.imu.counter;

  m.request(DriveRequest::Enable);
  int enabled_at = -1;
  const double tau = 0.3;  // 100 per mille of 3 A * 1 Nm/A
  const int n = 1000;
  for (int k = 0; k < n; ++k) {
    s = m.cycle(all(tau));
    REQUIRE(s.ok);
    if (s.torque_enabled && enabled_at < 0) enabled_at = k;
  }
  // shutdown, switch on, enable operation: three exchanges plus the one that reads it back
  CHECK(enabled_at >= 3);
  CHECK(enabled_at <= 6);
  for (int j = 0; j < 3; ++j) {
    CHECK(s.state[j] == DriveState::OperationEnabled);
    CHECK(s.tau_measured_Nm[j] == Approx(0.3).epsilon(1e-9));  // 100 per mille back
  }
  // The plant: J = 0.5 kg m^2, b = 0.2 Nm s/rad under 0.3 Nm for ~(n - enabled_at) ms:
  // q - q0 = v (t - T (1 - exp(-t/T))), v = tau/b, T = J/b (current loop 0.5 ms, one cycle delay).
  const double t = (n - enabled_at - 1) * 1e-3;
  const double v = tau / 0.2, T = 0.5 / 0.2;
  const double dq = v * (t - T * (1 - std::exp(-t / T)));
  CHECK(s.q_rad[0] - q0 == Approx(dq).epsilon(0.02));
  CHECK(s.q_rad[1] == Approx(s.q_rad[0]).margin(1e-9));
  // One IMU sample per cycle.
  CHECK(s.imu.counter - c0 == static_cast<std::uint32_t>(n));
  CHECK_FALSE(s.imu_stalled);

  // Saturation at the configured 40 Nm: 13333 per mille.
  s = m.cycle(all(100.0));
  CHECK(s.saturated[0]);
  for (int k = 0; k < 10; ++k) s = m.cycle(all(100.0));  // the drive's current loop settles
  CHECK(s.tau_measured_Nm[0] == Approx(40.0).margin(0.003));
  m.stop();
}

TEST_CASE("a wrong identity stops the start-up with a message naming position, expected and found") {
  REQUIRE_BUS_NAMESPACE();
  Emulator emu({"--wrong-identity", "2"});
  Master m(load_hardware(kBench));
  try {
    m.start("ecm0");
    FAIL("start() accepted a bus with a wrong drive at position 2");
  } catch (const MasterError& e) {
    const std::string msg = e.what();
    CHECK_THAT(msg, Contains("refusing to start"));
    CHECK_THAT(msg, Contains("position 2 (drive2): expected vendor 0x0000006a product 0x03000600, found vendor "
                             "0x0000006a product 0x03000601 (\"S300/S400/S600/S700\")"));
    CHECK_THAT(msg, !Contains("position 1"));
  }
}

TEST_CASE("a drive fault withdraws the torque, is reset with one edge and the drive comes back") {
  REQUIRE_BUS_NAMESPACE();
  Bus bus({"--at", "100:fault 2"});
  Master& m = bus.m;
  bool saw_fault = false, back = false;
  int fault_cycles = 0;
  for (int k = 0; k < 400; ++k) {
    const JointSample s = m.cycle(all(0.3));
    REQUIRE(s.ok);
    if (s.state[1] == DriveState::Fault || s.state[1] == DriveState::FaultReactionActive) {
      saw_fault = true;
      ++fault_cycles;
      CHECK_FALSE(s.torque_enabled);
    }
    if (saw_fault && s.state[1] == DriveState::OperationEnabled) back = true;
    CHECK(s.state[0] != DriveState::Fault);  // the others are not touched
  }
  CHECK(saw_fault);
  CHECK(back);
  CHECK(fault_cycles <= 4);
}

TEST_CASE("the control socket injects a held fault: three resets, then the drive stays in fault") {
  REQUIRE_BUS_NAMESPACE();
  const std::string ctl = "/tmp/reflex_emu_ctl_" + std::to_string(getpid());
  Bus bus({"--control", ctl});
  Master& m = bus.m;
  const int fd = socket(AF_UNIX, SOCK_DGRAM, 0);
  sockaddr_un to{};
  to.sun_family = AF_UNIX;
  std::strncpy(to.sun_path, ctl.c_str(), sizeof to.sun_path - 1);
  JointSample s;
  for (int k = 0; k < 50; ++k) s = m.cycle(all(0.1));
  REQUIRE(s.torque_enabled);
  const std::string cmd = "fault-hold 3";
  REQUIRE(sendto(fd, cmd.data(), cmd.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof to) == static_cast<ssize_t>(cmd.size()));
  for (int k = 0; k < 300; ++k) s = m.cycle(all(0.1));
  CHECK(s.state[2] == DriveState::Fault);
  CHECK(s.state[0] == DriveState::OperationEnabled);
  CHECK_FALSE(s.torque_enabled);
  const std::string clear = "clear 3";
  sendto(fd, clear.data(), clear.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof to);
  for (int k = 0; k < 50; ++k) s = m.cycle(all(0.1));
  CHECK(s.state[2] == DriveState::Fault);  // the sequencer gave up after 3 resets ...
  m.request(DriveRequest::Disable);
  m.request(DriveRequest::Enable);        // ... until a new enable request
  for (int k = 0; k < 50; ++k) s = m.cycle(all(0.1));
  CHECK(s.state[2] == DriveState::OperationEnabled);
  close(fd);
}

TEST_CASE("dropped frames: no working counter for exactly those cycles, then normal") {
  REQUIRE_BUS_NAMESPACE();
  Bus bus({"--at", "50:drop 3"}, /*enable=*/false);
  Master& m = bus.m;
  // The start-up's own process data frames count as cycles for the emulator: find the 3 lost.
  int lost = 0, after = 0, max_lost_us = 0;
  for (int k = 0; k < 200; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    const JointSample s = m.cycle(all(0.0));
    const int us = static_cast<int>(
        std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - t0).count());
    if (!s.ok) { ++lost; CHECK(s.wkc == -1); max_lost_us = std::max(max_lost_us, us); }
    else if (lost) ++after;
  }
  CHECK(lost == 3);
  CHECK(after > 100);
  // What a lost frame costs (the receive waits kReceiveTimeout_us; SOEM's own read took 10-12
  // ms): printed, not asserted (the machine's load decides the tail).
  WARN("a lost frame took up to " << max_lost_us << " us (receive timeout " << kReceiveTimeout_us << " us)");
}

TEST_CASE("a slave that falls back to SAFE-OP keeps the working counter full; its AL status names it") {
  REQUIRE_BUS_NAMESPACE();
  Bus bus({"--at", "100:leave-op 2", "--at", "200:leave-op 4 preop"});
  Master& m = bus.m;
  int first_safeop = -1, first_preop = -1, full_wkc_safeop = 0;
  JointSample s;
  for (int k = 0; k < 300; ++k) {
    s = m.cycle(all(0.0));
    REQUIRE(s.wkc >= 0);
    if (s.al_position == 2 && first_safeop < 0) first_safeop = k;
    if (s.al_position == 2 && s.wkc == m.expected_wkc()) ++full_wkc_safeop;
    if (s.wkc != m.expected_wkc() && first_preop < 0) first_preop = k;
  }
  // Drive 2 in SAFE-OP: the ESC still takes its outputs (read 1 + write 2), the working counter
  // stays 10; only the AL status read of the same frame shows it (SAFE-OP 0x04 + error 0x10, sync
  // manager watchdog 0x001B).
  REQUIRE(first_safeop >= 0);
  CHECK(full_wkc_safeop > 50);
  // The IMU (position 4) in PRE-OP: its inputs are no longer exchanged, the counter is 10 - 1;
  // drive 2 is still the first slave out of OP.
  CHECK(first_preop > first_safeop);
  CHECK(s.wkc == 9);
  CHECK(s.al_position == 2);
  CHECK(s.al.status == 0x14);
  CHECK(s.al.code == 0x001B);
  CHECK(std::string(al_state_text(s.al.status)) == "SAFE-OP");
  CHECK_THAT(al_code_text(s.al.code), Contains("watchdog"));
  // The drive out of OP holds its outputs safe: it left operation enabled by itself.
  CHECK(s.state[1] != DriveState::OperationEnabled);
  CHECK(s.state[0] == DriveState::OperationEnabled);
}

TEST_CASE("an IMU counter stall is flagged after the configured cycles") {
  REQUIRE_BUS_NAMESPACE();
  Bus bus({"--at", "60:stall", "--at", "160:unstall"}, /*enable=*/false);
  Master& m = bus.m;
  int stalled = 0, first = -1;
  for (int k = 0; k < 250; ++k) {
    const JointSample s = m.cycle(all(0.0));
    REQUIRE(s.ok);
    if (s.imu_stalled) { ++stalled; if (first < 0) first = k; }
  }
  // 100 cycles without a new sample; flagged from the 10th unchanged one on.
  CHECK(stalled == 100 - 10 + 1);
}

TEST_CASE("link down: frames are lost while it lasts, the watchdog quick-stops, the bus answers again") {
  REQUIRE_BUS_NAMESPACE();
  Bus bus({"--at", "50:link-down 100"});
  Master& m = bus.m;
  int lost = 0, ok_after = 0, enabled_before = 0;
  const auto t0 = std::chrono::steady_clock::now();
  double first_lost_s = -1, last_lost_s = -1, watchdog_s = -1, last_ok_s = 0;
  JointSample s;
  for (int k = 0; k < 400; ++k) {
    s = m.cycle(all(0.0));
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!s.ok) { ++lost; if (first_lost_s < 0) first_lost_s = t; last_lost_s = t; }
    else if (lost) ++ok_after;
    else { last_ok_s = t; if (s.torque_enabled) ++enabled_before; }
    if (s.watchdog_expired && watchdog_s < 0) watchdog_s = t;
    usleep(500);
  }
  INFO("last good " << last_ok_s << " s, lost from " << first_lost_s << " s to " << last_lost_s << " s, watchdog at "
       << watchdog_s << " s");
  // The 100 ms outage is seen as such (a lost cycle costs SOEM's receive timeout or more: with
  // the carrier gone ~10 ms were measured, docs/ethercat.md), then every frame comes back.
  CHECK(enabled_before > 10);
  CHECK(lost >= 5);
  CHECK(last_lost_s - first_lost_s == Approx(0.1).margin(0.05));
  CHECK(ok_after >= 100);
  // The 10 ms watchdog expired during the outage, and the drives were quick-stopped once the
  // bus answered again.
  CHECK(watchdog_s >= last_ok_s + 0.010);
  CHECK(watchdog_s <= last_ok_s + 0.03);
  CHECK(s.watchdog_expired);
  for (int j = 0; j < 3; ++j) CHECK(s.state[j] == DriveState::SwitchOnDisabled);
  CHECK_FALSE(s.torque_enabled);
  // A new enable request clears it.
  m.request(DriveRequest::Enable);
  for (int k = 0; k < 10; ++k) s = m.cycle(all(0.0));
  CHECK_FALSE(s.watchdog_expired);
  CHECK(s.torque_enabled);
}

TEST_CASE("overspeed: a joint faster than limits.speed_radps quick-stops every drive") {
  REQUIRE_BUS_NAMESPACE();
  Bus bus({});
  Master& m = bus.m;
  int tripped = -1;
  JointSample s;
  for (int k = 0; k < 400; ++k) {
    s = m.cycle(all(40.0));
    if (tripped < 0 && s.overspeed[0]) tripped = k;
  }
  // 40 Nm on J = 0.5 kg m^2 (b = 0.2): 10 rad/s after ~126 ms.
  CHECK(tripped >= 115);
  CHECK(tripped <= 140);
  for (int j = 0; j < 3; ++j) CHECK(s.state[j] == DriveState::SwitchOnDisabled);
  CHECK_FALSE(s.torque_enabled);
}
