// The bench's hardware config: the shipped file loads with the published identities and
// layouts; every bad key, bad value and missing slave is refused naming file, key, expected
// and actual; the identity check names position, expected and found.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

#include "reflex/config/yaml_reader.h"
#include "reflex/ethercat/hardware_config.h"
#include "reflex/ethercat/identity.h"

using namespace reflex::ethercat;
using reflex::config::ConfigError;
using Catch::Matchers::Contains;

namespace {
const std::string kBench = std::string(REFLEX_SOURCE_DIR) + "/config/hardware/imes_bench.yaml";

std::string slurp(const std::string& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// The shipped file with `from` replaced by `to` (must occur), written to a temporary file.
std::string variant(const std::string& from, const std::string& to, int nth = 0) {
  std::string text = slurp(kBench);
  size_t at = text.find(from);
  for (int i = 0; i < nth && at != std::string::npos; ++i) at = text.find(from, at + 1);
  REQUIRE(at != std::string::npos);
  text.replace(at, from.size(), to);
  const std::string p = "/tmp/reflex_hw_" + std::to_string(getpid()) + ".yaml";
  std::ofstream(p) << text;
  return p;
}

std::string error_of(const std::string& path) {
  try {
    load_hardware(path);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("the shipped bench file: identities, layouts, scaling, IMU") {
  const HardwareConfig c = load_hardware(kBench);
  CHECK(c.interface == "eth1");
  CHECK(c.cycle_time_s == Approx(1e-3));
  CHECK(c.watchdog_s == Approx(10e-3));
  for (int j = 0; j < kNumDrives; ++j) {
    const DriveSlave& d = c.drives[j];
    CHECK(d.joint == j);
    CHECK(d.position == j + 1);
    CHECK(d.identity.vendor == 106);
    CHECK(d.identity.product == 0x03000600u);
    CHECK(d.rx.index == 0x1703);
    CHECK(d.tx.index == 0x1B03);
    CHECK(d.rx.sync_manager == 2);
    CHECK(d.tx.sync_manager == 3);
    CHECK(d.layout.rx_bytes == 4);
    CHECK(d.layout.tx_bytes == 8);
    CHECK(d.layout.off_torque == 0);
    CHECK(d.layout.off_controlword == 2);
    CHECK(d.layout.off_position == 0);
    CHECK(d.layout.off_current == 4);
    CHECK(d.layout.off_statusword == 6);
    CHECK(d.scaling.increments_per_rev == 1048576.0);
    CHECK(d.scaling.torque_limit_Nm == 40.0);
  }
  CHECK(c.imu.position == 4);
  CHECK(c.imu.identity.vendor == 1946);
  CHECK(c.imu.identity.product == 0x1234ABCDu);
  CHECK(c.imu.tx.index == 0x1A00);
  CHECK(c.imu.tx.sync_manager == 1);
  CHECK(c.imu.layout.tx_bytes == 28);
  CHECK(c.imu.layout.off_counter == 24);
  CHECK(c.imu.layout.off_gyro[0] == 12);
}

TEST_CASE("IMU units, roles and axis map") {
  const std::string p = variant("acc_unit: m/s2", "acc_unit: g");
  std::string t = slurp(p);
  auto rep = [&](const std::string& a, const std::string& b) { t.replace(t.find(a), a.size(), b); };
  rep("gyro_unit: rad/s", "gyro_unit: deg/s");
  rep("acc_axis: [1, 2, 3]", "acc_axis: [2, -1, 3]");
  rep("entry_roles: [acc_x, acc_y, acc_z, gyro_x, gyro_y, gyro_z, counter]",
      "entry_roles: [gyro_x, gyro_y, gyro_z, acc_x, acc_y, acc_z, counter]");
  std::ofstream(p) << t;
  const HardwareConfig c = load_hardware(p);
  CHECK(c.imu.layout.off_gyro[0] == 0);
  CHECK(c.imu.layout.off_acc[0] == 12);
  ImuInputs raw;
  raw.acc = {0.5f, 0.25f, -1.0f};
  raw.gyro = {90.0f, 0.0f, -45.0f};
  raw.counter = 7;
  const ImuSample s = scale_imu(c.imu, raw);
  CHECK(s.acc_mps2[0] == Approx(0.25 * 9.80665));
  CHECK(s.acc_mps2[1] == Approx(-0.5 * 9.80665));
  CHECK(s.acc_mps2[2] == Approx(-9.80665));
  CHECK(s.gyro_radps[0] == Approx(M_PI / 2));
  CHECK(s.gyro_radps[2] == Approx(-M_PI / 4));
  CHECK(s.counter == 7u);
}

TEST_CASE("bad key: an unknown key is refused with the file, the key and the known ones") {
  const std::string e = error_of(variant("    scaling:\n", "    scalings:\n"));
  CHECK_THAT(e, Contains("reflex_hw_"));
  CHECK_THAT(e, Contains("drives[0].scaling"));  // missing the required one
  const std::string e2 = error_of(variant("  cycle_time_ms: 1.0", "  cycle_time_ms: 1.0\n  cycle_ms: 1.0"));
  CHECK_THAT(e2, Contains("key 'bus.cycle_ms': unknown key"));
  const std::string e3 = error_of(variant("      sign: 1 ", "      sign: 1\n      signs: 1 ", 1));
  CHECK_THAT(e3, Contains("key 'drives[1].scaling.signs': unknown key"));
}

TEST_CASE("bad values: each names key, expected and actual") {
  CHECK_THAT(error_of(variant("      sign: 1 ", "      sign: 2 ")),
             Contains("key 'drives[0].scaling.sign': expected 1 or -1, got 2"));
  CHECK_THAT(error_of(variant("cycle_time_ms: 1.0", "cycle_time_ms: 0")),
             Contains("key 'bus.cycle_time_ms': expected a value in [0.125, 100], got 0"));
  CHECK_THAT(error_of(variant("watchdog_ms: 10.0", "watchdog_ms: 1.5")),
             Contains("key 'bus.watchdog_ms': expected at least two cycles"));
  CHECK_THAT(error_of(variant("vendor_id: 0x6A", "vendor_id: -1", 2)),
             Contains("key 'drives[2].vendor_id': expected an integer in 0..4294967295, got -1"));
  CHECK_THAT(error_of(variant("interface: eth1", "interface: \"\"")),
             Contains("key 'bus.interface': expected a network interface name"));
  CHECK_THAT(error_of(variant("{index: 0x6074, subindex: 0, bits: 16}", "{index: 0x6074, subindex: 0, bits: 32}")),
             Contains("key 'drives[0].rx_pdo.entries': expected 0x6074:00 with 16 bits, got 32 bits"));
  CHECK_THAT(error_of(variant("{index: 0x6041, subindex: 0, bits: 16}", "{index: 0x6042, subindex: 0, bits: 16}")),
             Contains("key 'drives[0].tx_pdo.entries': expected an entry 0x6041:00, got none"));
  CHECK_THAT(error_of(variant("{index: 0x6077, subindex: 0, bits: 16}", "{index: 0x6077, subindex: 0, bits: 12}")),
             Contains("bits': expected 8, 16, 32 or 64 (whole bytes), got 12"));
  CHECK_THAT(error_of(variant("torque_Nm: 40.0", "torque_Nm: 200.0")),
             Contains("key 'drives[0].limits.torque_Nm': expected at most 98.3"));
  CHECK_THAT(error_of(variant("acc_unit: m/s2", "acc_unit: mps2")),
             Contains("key 'imu.acc_unit': expected one of m/s2|g, got 'mps2'"));
  CHECK_THAT(error_of(variant("acc_axis: [1, 2, 3]", "acc_axis: [1, 1, 3]")),
             Contains("key 'imu.acc_axis': expected a permutation of the sensor axes 1, 2, 3 with signs, got [1, 1, 3]"));
  CHECK_THAT(error_of(variant("subindex: 7, bits: 32, type: uint32", "subindex: 7, bits: 32, type: float32")),
             Contains("key 'imu.tx_pdo.entries[6]': expected a 32-bit uint32 for role counter, got 32-bit float32"));
  CHECK_THAT(error_of(variant("gyro_z, counter]", "gyro_z, gyro_z]")),
             Contains("key 'imu.entry_roles[6]': expected each role once, got 'gyro_z' again"));
  CHECK_THAT(error_of(variant("delay_ms: 3 ", "delay_ms: 51 ")), Contains("key 'imu.delay_ms'"));
}

TEST_CASE("the IMU board's transport delay: the paper's 3 ms by default, a --set overrides it") {
  CHECK(load_hardware(kBench).imu.delay_ms == 3);
  CHECK(load_hardware(kBench, {"imu.delay_ms=0"}).imu.delay_ms == 0);
}

TEST_CASE("missing or doubled slaves are refused") {
  // Two drives: cut drive3's block out.
  std::string t = slurp(kBench);
  const size_t a = t.find("  - name: drive3");
  const size_t b = t.find("\nimu:");
  t.erase(a, b - a);
  const std::string p = "/tmp/reflex_hw_missing_" + std::to_string(getpid()) + ".yaml";
  std::ofstream(p) << t;
  CHECK_THAT(error_of(p), Contains("key 'drives': expected a list of 3 drives (one per active joint), got a list of 2"));
  // No IMU.
  std::string t2 = slurp(kBench);
  t2.erase(t2.find("\nimu:"));
  std::ofstream(p) << t2;
  CHECK_THAT(error_of(p), Contains("key 'imu': required value is missing"));
  // A position twice / a gap.
  CHECK_THAT(error_of(variant("  position: 4 ", "  position: 3 ")),
             Contains("expected the positions 1..4 each once, got 1 2 3 3"));
  CHECK_THAT(error_of(variant("  position: 4 ", "  position: 5 ")),
             Contains("expected the positions 1..4 each once, got 1 2 3 5"));
  CHECK_THAT(error_of(variant("    joint: 2", "    joint: 0")),
             Contains("key 'drives[2].joint': expected each joint 0..2 once, got 0 again"));
  CHECK_THAT(error_of("/nonexistent/hw.yaml"), Contains("/nonexistent/hw.yaml"));
}

TEST_CASE("identity check: a match passes; a mismatch names position, expected and found") {
  const HardwareConfig c = load_hardware(kBench);
  std::vector<FoundSlave> bus;
  for (int i = 1; i <= 3; ++i) bus.push_back({i, {106, 0x03000600}, "S300/S400/S600/S700"});
  bus.push_back({4, {1946, 0x1234ABCD}, "imu to ethercat"});
  CHECK(check_identities(c, bus).empty());

  auto wrong = bus;
  wrong[1].identity.product = 0x03000601;
  auto e = check_identities(c, wrong);
  REQUIRE(e.size() == 1);
  CHECK(e[0] == "position 2 (drive2): expected vendor 0x0000006a product 0x03000600, found vendor "
                "0x0000006a product 0x03000601 (\"S300/S400/S600/S700\")");

  // IMU and a drive swapped on the bus: both positions named.
  auto swapped = bus;
  std::swap(swapped[2].identity, swapped[3].identity);
  e = check_identities(c, swapped);
  REQUIRE(e.size() == 2);
  CHECK_THAT(e[0], Contains("position 3 (drive3): expected vendor 0x0000006a"));
  CHECK_THAT(e[1], Contains("position 4 (imu): expected vendor 0x0000079a product 0x1234abcd, found vendor 0x0000006a"));

  auto missing = bus;
  missing.pop_back();
  e = check_identities(c, missing);
  REQUIRE(e.size() == 2);
  CHECK(e[0] == "expected 4 slaves (" + kBench + "), found 3");
  CHECK_THAT(e[1], Contains("position 4 (imu): expected vendor 0x0000079a product 0x1234abcd, found no slave"));
}
