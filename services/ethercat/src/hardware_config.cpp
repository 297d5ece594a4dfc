#include "reflex/ethercat/hardware_config.h"

#include <cmath>
#include <set>
#include <sstream>

#include "reflex/config/yaml_reader.h"
#include "reflex/ethercat/identity.h"

namespace reflex::ethercat {
namespace {

using config::ConfigError;
using config::Reader;

std::uint32_t get_unsigned(Reader& r, const std::string& key, std::uint64_t max) {
  std::int64_t v = 0;
  r.get(key, v, true);
  if (v < 0 || static_cast<std::uint64_t>(v) > max)
    r.fail(key, "an integer in 0.." + std::to_string(max), std::to_string(v));
  return static_cast<std::uint32_t>(v);
}

std::string entry_name(const PdoEntry& e) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "0x%04X:%02X", e.index, e.subindex);
  return buf;
}

PdoMapping read_pdo(Reader& parent, const std::string& key, std::vector<std::string>* types) {
  if (!parent.has(key)) parent.missing(key);
  Reader r = parent.child(key);
  PdoMapping m;
  m.index = static_cast<std::uint16_t>(get_unsigned(r, "index", 0xFFFF));
  r.get_range("sync_manager", m.sync_manager, 0, 7, true);
  if (!r.has("entries")) r.missing("entries");
  auto entries = r.children("entries");
  if (entries.empty()) r.fail("entries", "a non-empty list of {index, subindex, bits}", "an empty list");
  for (auto& e : entries) {
    PdoEntry pe;
    pe.index = static_cast<std::uint16_t>(get_unsigned(e, "index", 0xFFFF));
    pe.subindex = static_cast<std::uint8_t>(get_unsigned(e, "subindex", 0xFF));
    const std::uint32_t bits = get_unsigned(e, "bits", 64);
    if (bits != 8 && bits != 16 && bits != 32 && bits != 64)
      e.fail("bits", "8, 16, 32 or 64 (whole bytes)", std::to_string(bits));
    pe.bits = static_cast<std::uint8_t>(bits);
    if (types) {
      std::string t;
      e.get("type", t, true);
      e.check_one_of("type", t, {"float32", "uint32"});
      types->push_back(t);
    }
    e.finish();
    m.entries.push_back(pe);
  }
  r.finish();
  return m;
}

// Byte offset of index:subindex with the given width in m; fails naming the PDO otherwise.
int offset_of(Reader& r, const std::string& key, const PdoMapping& m, std::uint16_t index, int bits) {
  int off = 0;
  int found = -1;
  for (const auto& e : m.entries) {
    if (e.index == index && e.subindex == 0) {
      if (found >= 0) r.fail(key + ".entries", "0x" + entry_name({index, 0, 0}) + " once", "twice");
      if (e.bits != bits)
        r.fail(key + ".entries", entry_name(e) + " with " + std::to_string(bits) + " bits",
               std::to_string(e.bits) + " bits");
      found = off;
    }
    off += e.bits / 8;
  }
  if (found < 0) r.fail(key + ".entries", "an entry " + entry_name({index, 0, 0}), "none");
  return found;
}

void read_identity(Reader& r, Identity& id) {
  id.vendor = get_unsigned(r, "vendor_id", 0xFFFFFFFFull);
  id.product = get_unsigned(r, "product_code", 0xFFFFFFFFull);
}

std::array<int, 3> read_axes(Reader& r, const std::string& key) {
  std::vector<double> v;
  r.get(key, v, true);
  if (v.size() != 3) r.fail(key, "a list of 3 signed axes (+-1, +-2, +-3)", "a list of " + std::to_string(v.size()));
  std::array<int, 3> a{};
  std::set<int> used;
  for (int i = 0; i < 3; ++i) {
    const int k = static_cast<int>(v[i]);
    if (static_cast<double>(k) != v[i] || k == 0 || std::abs(k) > 3 || !used.insert(std::abs(k)).second) {
      std::ostringstream os;
      os << v[0] << ", " << v[1] << ", " << v[2];
      r.fail(key, "a permutation of the sensor axes 1, 2, 3 with signs", "[" + os.str() + "]");
    }
    a[i] = k;
  }
  return a;
}

DriveSlave read_drive(Reader& r) {
  DriveSlave d;
  r.get("name", d.name, true);
  r.get_range("position", d.position, 1, 65535, true);
  r.get_range("joint", d.joint, 0, kNumDrives - 1, true);
  read_identity(r, d.identity);
  d.rx = read_pdo(r, "rx_pdo", nullptr);
  d.tx = read_pdo(r, "tx_pdo", nullptr);
  d.layout.rx_bytes = d.rx.bytes();
  d.layout.tx_bytes = d.tx.bytes();
  d.layout.off_torque = offset_of(r, "rx_pdo", d.rx, 0x6074, 16);
  d.layout.off_controlword = offset_of(r, "rx_pdo", d.rx, 0x6040, 16);
  d.layout.off_position = offset_of(r, "tx_pdo", d.tx, 0x6064, 32);
  d.layout.off_current = offset_of(r, "tx_pdo", d.tx, 0x6077, 16);
  d.layout.off_statusword = offset_of(r, "tx_pdo", d.tx, 0x6041, 16);

  if (!r.has("scaling")) r.missing("scaling");
  Reader s = r.child("scaling");
  auto& sc = d.scaling;
  s.get_positive("rated_current_A", sc.rated_current_A, true);
  s.get_positive("torque_constant_NmpA", sc.torque_constant_NmpA, true);
  s.get_positive("gear_ratio", sc.gear_ratio, true);
  s.get_positive("increments_per_rev", sc.increments_per_rev, true);
  s.get("sign", sc.sign, true);
  if (sc.sign != 1.0 && sc.sign != -1.0) s.fail("sign", "1 or -1", std::to_string(sc.sign));
  s.get_range("position_offset_rad", sc.position_offset_rad, -2 * M_PI, 2 * M_PI);
  s.finish();

  if (!r.has("limits")) r.missing("limits");
  Reader l = r.child("limits");
  l.get_positive("torque_Nm", sc.torque_limit_Nm, true);
  l.get_positive("speed_radps", d.speed_limit_radps, true);
  // The limit must be reachable: at most the int16 setpoint's range.
  const double max_Nm = 32767.0 * sc.nm_per_permille();
  if (sc.torque_limit_Nm > max_Nm)
    l.fail("torque_Nm", "at most " + std::to_string(max_Nm) + " (32767 per mille of the rated current)",
           std::to_string(sc.torque_limit_Nm));
  l.finish();
  r.finish();
  return d;
}

ImuSlave read_imu(Reader& r) {
  ImuSlave m;
  r.get("name", m.name, true);
  r.get_range("position", m.position, 1, 65535, true);
  read_identity(r, m.identity);
  std::vector<std::string> types;
  m.tx = read_pdo(r, "tx_pdo", &types);
  m.layout.tx_bytes = m.tx.bytes();
  std::vector<std::string> roles;
  r.get("entry_roles", roles, true);
  const std::vector<std::string> all = {"acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "counter"};
  if (roles.size() != m.tx.entries.size())
    r.fail("entry_roles", "one role per tx_pdo entry (" + std::to_string(m.tx.entries.size()) + ")",
           std::to_string(roles.size()) + " roles");
  std::set<std::string> seen;
  int off = 0;
  for (size_t i = 0; i < roles.size(); ++i) {
    const std::string key = "entry_roles[" + std::to_string(i) + "]";
    r.check_one_of(key, roles[i], all);
    if (!seen.insert(roles[i]).second) r.fail(key, "each role once", "'" + roles[i] + "' again");
    const bool counter = roles[i] == "counter";
    const std::string want = counter ? "uint32" : "float32";
    if (types[i] != want || m.tx.entries[i].bits != 32)
      r.fail("tx_pdo.entries[" + std::to_string(i) + "]", "a 32-bit " + want + " for role " + roles[i],
             std::to_string(m.tx.entries[i].bits) + "-bit " + types[i]);
    const int axis = roles[i].back() - 'x';
    if (counter) m.layout.off_counter = off;
    else if (roles[i][0] == 'a') m.layout.off_acc[axis] = off;
    else m.layout.off_gyro[axis] = off;
    off += 4;
  }
  for (const auto& role : all)
    if (!seen.count(role)) r.fail("entry_roles", "every role of acc_x..z, gyro_x..z, counter", "no " + role);

  std::string acc_unit = "m/s2", gyro_unit = "rad/s";
  r.get("acc_unit", acc_unit, true);
  r.check_one_of("acc_unit", acc_unit, {"m/s2", "g"});
  r.get("gyro_unit", gyro_unit, true);
  r.check_one_of("gyro_unit", gyro_unit, {"rad/s", "deg/s"});
  m.acc_scale_mps2 = acc_unit == "g" ? 9.80665 : 1.0;
  m.gyro_scale_radps = gyro_unit == "deg/s" ? M_PI / 180.0 : 1.0;
  m.acc_axis = read_axes(r, "acc_axis");
  m.gyro_axis = read_axes(r, "gyro_axis");
  r.get_range("counter_stall_cycles", m.counter_stall_cycles, 1, 10000);
  r.get_range("delay_ms", m.delay_ms, 0, 50);
  r.finish();
  return m;
}

}  // namespace

int PdoMapping::bytes() const {
  int b = 0;
  for (const auto& e : entries) b += e.bits / 8;
  return b;
}

HardwareConfig load_hardware(const std::string& path, const std::vector<std::string>& sets) {
  if (path.empty()) throw ConfigError("hardware config: a file is required (config/hardware/*.yaml)");
  Reader root = config::load_service_config(path, sets);
  HardwareConfig c;
  c.file = path;
  if (!root.has("bus")) root.missing("bus");
  Reader bus = root.child("bus");
  bus.get("interface", c.interface, true);
  if (c.interface.empty() || c.interface.size() > 15)
    bus.fail("interface", "a network interface name of 1..15 characters", "'" + c.interface + "'");
  double cycle_ms = 1.0, watchdog_ms = 10.0;
  bus.get_range("cycle_time_ms", cycle_ms, 0.125, 100.0, true);
  bus.get_range("watchdog_ms", watchdog_ms, 1.0, 1000.0, true);
  if (watchdog_ms < 2 * cycle_ms)
    bus.fail("watchdog_ms", "at least two cycles (" + std::to_string(2 * cycle_ms) + " ms)", std::to_string(watchdog_ms));
  c.cycle_time_s = cycle_ms * 1e-3;
  c.watchdog_s = watchdog_ms * 1e-3;
  bus.get_range("max_lost_frames", c.max_lost_frames, 1, 1000, false);
  bus.finish();

  if (!root.has("drives")) root.missing("drives");
  auto drives = root.children("drives");
  if (static_cast<int>(drives.size()) != kNumDrives)
    root.fail("drives", "a list of " + std::to_string(kNumDrives) + " drives (one per active joint)",
              "a list of " + std::to_string(drives.size()));
  std::array<bool, kNumDrives> have{};
  for (auto& dr : drives) {
    DriveSlave d = read_drive(dr);
    if (have[d.joint]) dr.fail("joint", "each joint 0..2 once", std::to_string(d.joint) + " again");
    have[d.joint] = true;
    c.drives[d.joint] = d;
  }
  if (!root.has("imu")) root.missing("imu");
  Reader imu = root.child("imu");
  c.imu = read_imu(imu);

  // Positions: exactly 1..N, each once (the bus numbers its slaves consecutively).
  std::set<int> pos;
  for (const auto& d : c.drives) pos.insert(d.position);
  pos.insert(c.imu.position);
  if (static_cast<int>(pos.size()) != c.slave_count() || *pos.rbegin() != c.slave_count()) {
    std::string got;
    for (const auto& d : c.drives) got += std::to_string(d.position) + " ";
    got += std::to_string(c.imu.position);
    root.fail("drives[].position, imu.position", "the positions 1.." + std::to_string(c.slave_count()) + " each once",
              got);
  }
  root.finish();
  return c;
}

ImuSample scale_imu(const ImuSlave& imu, const ImuInputs& raw) {
  ImuSample s;
  for (int i = 0; i < 3; ++i) {
    const int a = imu.acc_axis[i], g = imu.gyro_axis[i];
    s.acc_mps2[i] = (a > 0 ? 1.0 : -1.0) * imu.acc_scale_mps2 * raw.acc[std::abs(a) - 1];
    s.gyro_radps[i] = (g > 0 ? 1.0 : -1.0) * imu.gyro_scale_radps * raw.gyro[std::abs(g) - 1];
  }
  s.counter = raw.counter;
  return s;
}

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

std::vector<std::string> check_identities(const HardwareConfig& cfg, const std::vector<FoundSlave>& found) {
  std::vector<std::string> errs;
  if (static_cast<int>(found.size()) != cfg.slave_count())
    errs.push_back("expected " + std::to_string(cfg.slave_count()) + " slaves (" + cfg.file + "), found " +
                   std::to_string(found.size()));
  auto check = [&](int position, const std::string& name, const Identity& want) {
    for (const auto& f : found) {
      if (f.position != position) continue;
      if (f.identity.vendor != want.vendor || f.identity.product != want.product)
        errs.push_back("position " + std::to_string(position) + " (" + name + "): expected vendor " +
                       hex32(want.vendor) + " product " + hex32(want.product) + ", found vendor " +
                       hex32(f.identity.vendor) + " product " + hex32(f.identity.product) +
                       (f.name.empty() ? "" : " (\"" + f.name + "\")"));
      return;
    }
    errs.push_back("position " + std::to_string(position) + " (" + name + "): expected vendor " +
                   hex32(want.vendor) + " product " + hex32(want.product) + ", found no slave");
  };
  for (const auto& d : cfg.drives) check(d.position, d.name, d.identity);
  check(cfg.imu.position, cfg.imu.name, cfg.imu.identity);
  return errs;
}

}  // namespace reflex::ethercat
