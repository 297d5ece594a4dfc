#include "slaves.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "reflex/ethercat/pdo.h"

namespace reflex::ethercat::emu {
namespace {

// ESC register addresses (ETG.1000.4).
constexpr std::uint16_t kRegStation = 0x0010;
constexpr std::uint16_t kRegDlStatus = 0x0110;
constexpr std::uint16_t kRegAlControl = 0x0120;
constexpr std::uint16_t kRegAlStatus = 0x0130;
constexpr std::uint16_t kRegAlCode = 0x0134;
constexpr std::uint16_t kRegPdiControl = 0x0140;
constexpr std::uint16_t kRegEepControl = 0x0502;
constexpr std::uint16_t kRegEepAddress = 0x0504;
constexpr std::uint16_t kRegEepData = 0x0508;
constexpr std::uint16_t kRegFmmu = 0x0600;
constexpr std::uint16_t kRegSm = 0x0800;

// AL status codes (ETG.1000.6 table 11).
constexpr std::uint16_t kAlInvalidTransition = 0x0011;
constexpr std::uint16_t kAlUnknownState = 0x0012;
constexpr std::uint16_t kAlInvalidMailbox = 0x0016;
constexpr std::uint16_t kAlInvalidOutputs = 0x001D;
constexpr std::uint16_t kAlInvalidInputs = 0x001E;

// SDO abort codes (CiA 301).
constexpr std::uint32_t kAbortNoObject = 0x06020000;
constexpr std::uint32_t kAbortNoSubindex = 0x06090011;
constexpr std::uint32_t kAbortReadOnly = 0x06010002;
constexpr std::uint32_t kAbortValueRange = 0x06090030;
constexpr std::uint32_t kAbortState = 0x08000022;
constexpr std::uint32_t kAbortCommand = 0x05040001;

bool overlaps(int a, int alen, int b, int blen) { return a < b + blen && b < a + alen; }

void push_bytes(std::vector<std::uint16_t>& w, const std::vector<std::uint8_t>& b) {
  for (size_t i = 0; i < b.size(); i += 2)
    w.push_back(static_cast<std::uint16_t>(b[i] | ((i + 1 < b.size() ? b[i + 1] : 0) << 8)));
}
void category(std::vector<std::uint16_t>& w, std::uint16_t type, std::vector<std::uint8_t> data) {
  if (data.size() % 2) data.push_back(0);
  w.push_back(type);
  w.push_back(static_cast<std::uint16_t>(data.size() / 2));
  push_bytes(w, data);
}
void le16(std::vector<std::uint8_t>& b, std::uint16_t v) { b.push_back(v & 0xFF); b.push_back(v >> 8); }

}  // namespace

std::vector<std::uint16_t> build_sii(const SiiSpec& s) {
  std::vector<std::uint16_t> w(0x40, 0);
  w[0x00] = 0x0C80;  // PDI control: none of our business, a plausible value
  auto put32 = [&](int at, std::uint32_t v) { w[at] = v & 0xFFFF; w[at + 1] = v >> 16; };
  put32(0x08, s.identity.vendor);
  put32(0x0A, s.identity.product);
  put32(0x0C, s.revision);
  put32(0x0E, s.serial);
  if (s.mailbox) {
    w[0x18] = s.mbx_out; w[0x19] = s.mbx_len;
    w[0x1A] = s.mbx_in;  w[0x1B] = s.mbx_len;
    w[0x1C] = 0x0004;  // CoE
  }
  w[0x3E] = 0x0001;  // EEPROM size (kbit - 1)
  w[0x3F] = 0x0001;  // SII version
  // Strings (category 10): string 1 = device name.
  std::vector<std::uint8_t> str = {1, static_cast<std::uint8_t>(s.name.size())};
  str.insert(str.end(), s.name.begin(), s.name.end());
  category(w, 10, str);
  // General (category 30): name string 1; CoE details: SDO, PDO assign, PDO configuration.
  std::vector<std::uint8_t> gen(32, 0);
  gen[3] = 1;
  gen[5] = s.mailbox ? 0x0D : 0x00;
  category(w, 30, gen);
  category(w, 40, s.fmmus);
  std::vector<std::uint8_t> sm;
  for (const auto& m : s.sms) {
    le16(sm, m.start); le16(sm, m.length);
    sm.push_back(m.control); sm.push_back(0); sm.push_back(m.enable); sm.push_back(m.type);
  }
  category(w, 41, sm);
  if (!s.txpdos.empty()) {
    std::vector<std::uint8_t> p;
    for (const auto& pdo : s.txpdos) {
      le16(p, pdo.index);
      p.push_back(static_cast<std::uint8_t>(pdo.entries.size()));
      p.push_back(pdo.sm);
      p.push_back(0); p.push_back(0); le16(p, 0);  // DC sync, name, flags
      for (const auto& e : pdo.entries) {
        le16(p, e.index); p.push_back(e.subindex); p.push_back(0);
        p.push_back(0);  // data type (not needed by the master)
        p.push_back(e.bits); le16(p, 0);
      }
    }
    category(w, 50, p);
  }
  w.push_back(0xFFFF);
  return w;
}

Slave::Slave(int position, bool last, const SiiSpec& sii)
    : position_(position), last_(last), sii_(build_sii(sii)), has_mailbox_(sii.mailbox) {
  mem_[0x0000] = 0x11;  // type
  mem_[0x0001] = 0x01;  // revision
  mem_[0x0004] = 8;     // FMMUs
  mem_[0x0005] = 8;     // sync managers
  mem_[0x0006] = 4;     // process RAM [KB]
  mem_[0x0007] = 0x0F;  // port descriptor: ports 0, 1 MII/EBUS
  mem_[0x0008] = 0x00;  // ESC features: no distributed clocks
  mem_[kRegAlStatus] = kInit;
  put_u16(&mem_[kRegPdiControl], 0x0005);
}

std::uint16_t Slave::station_address() const { return get_u16(&mem_[kRegStation]); }
std::uint16_t Slave::sm_start(int n) const { return get_u16(&mem_[kRegSm + 8 * n]); }
std::uint16_t Slave::sm_length(int n) const { return get_u16(&mem_[kRegSm + 8 * n + 2]); }
bool Slave::sm_enabled(int n) const { return (mem_[kRegSm + 8 * n + 6] & 0x01) != 0; }

void Slave::read(std::uint16_t ado, std::uint8_t* dst, int len, bool or_into) {
  // Registers computed on access.
  std::uint16_t dl = 0x0003 | 0x0010 | 0x0200 | 0x5000;  // PDI up, port 0 link+comm, 2/3 closed
  dl |= last_ ? 0x0400 : (0x0020 | 0x0800);              // port 1 open with comm, unless last
  put_u16(&mem_[kRegDlStatus], dl);
  put_u16(&mem_[kRegEepControl], 0x0040 | (get_u16(&mem_[kRegEepControl]) & 0x0700));  // 8-byte reads, never busy
  for (int n = 0; n < 8; ++n) mem_[kRegSm + 8 * n + 5] = 0;
  if (has_mailbox_) mem_[kRegSm + 8 + 5] = mbx_in_full_ ? 0x08 : 0x00;  // SM1 status: mailbox full
  for (int i = 0; i < len; ++i) {
    const int a = ado + i;
    const std::uint8_t v = a < kMemBytes ? mem_[a] : 0;
    dst[i] = or_into ? static_cast<std::uint8_t>(dst[i] | v) : v;
  }
  // Reading the last byte of the input mailbox empties it.
  if (has_mailbox_ && mbx_in_full_ && sm_length(1) > 0) {
    const int last = sm_start(1) + sm_length(1) - 1;
    if (last >= ado && last < ado + len) mbx_in_full_ = false;
  }
}

void Slave::write(std::uint16_t ado, const std::uint8_t* src, int len) {
  for (int i = 0; i < len; ++i) {
    const int a = ado + i;
    if (a >= kMemBytes) break;
    if (a < 0x0010 || (a >= kRegDlStatus && a < kRegDlStatus + 2) || (a >= kRegAlStatus && a < kRegAlStatus + 6))
      continue;  // read-only registers
    if (a >= kRegSm && a < kRegSm + 64 && (a - kRegSm) % 8 == 5) continue;  // SM status
    if (a >= kRegEepData && a < kRegEepData + 8) continue;
    mem_[a] = src[i];
  }
  if (overlaps(ado, len, kRegAlControl, 2)) al_control(get_u16(&mem_[kRegAlControl]));
  if (overlaps(ado, len, kRegEepControl, 2)) eeprom_command();
  // A write that reaches the output mailbox's last byte hands the request to the slave.
  if (has_mailbox_ && sm_length(0) > 0 && al_state() != kInit) {
    const int last = sm_start(0) + sm_length(0) - 1;
    if (last >= ado && last < ado + len) {
      const int n = handle_mailbox(&mem_[sm_start(0)], sm_length(0), &mem_[sm_start(1)], sm_length(1));
      if (n > 0) mbx_in_full_ = true;
    }
  }
}

void Slave::eeprom_command() {
  const std::uint16_t cmd = get_u16(&mem_[kRegEepControl]) & 0x0700;
  if (cmd != 0x0100) return;  // only reads; the emulated SII is not writable
  const std::uint32_t word = get_u32(&mem_[kRegEepAddress]);
  for (int i = 0; i < 4; ++i) {
    const std::uint32_t at = word + i;
    const std::uint16_t v = at < sii_.size() ? sii_[at] : 0xFFFF;
    put_u16(&mem_[kRegEepData + 2 * i], v);
  }
}

std::uint16_t Slave::check_transition(std::uint8_t from, std::uint8_t to) {
  if (to == kPreOp && has_mailbox_ && (sm_length(0) == 0 || sm_length(1) == 0 || !sm_enabled(0) || !sm_enabled(1)))
    return kAlInvalidMailbox;
  return 0;
}

void Slave::fall_back(std::uint8_t state, std::uint16_t code) {
  // What a slave does on a local error (e.g. its sync manager watchdog, code 0x001B): it goes
  // down on its own and sets the error flag; the master must acknowledge before it goes up.
  if (state >= al_state()) return;
  mem_[kRegAlStatus] = static_cast<std::uint8_t>(state | 0x10);
  put_u16(&mem_[kRegAlCode], code);
}

void Slave::al_control(std::uint16_t v) {
  const std::uint8_t req = v & 0x0F;
  const bool ack = (v & 0x10) != 0;
  std::uint8_t cur = al_state();
  const bool error = (mem_[kRegAlStatus] & 0x10) != 0;
  if (error && !ack && req > cur) return;  // an error must be acknowledged before going up
  std::uint16_t code = 0;
  if (req != kInit && req != kPreOp && req != kSafeOp && req != kOp) code = kAlUnknownState;
  else if (req == kSafeOp && cur == kInit) code = kAlInvalidTransition;
  else if (req == kOp && cur != kSafeOp && cur != kOp) code = kAlInvalidTransition;
  else if (req != cur && req > kInit) code = check_transition(cur, req);
  if (code == 0) {
    if (req == kInit) mbx_in_full_ = false;  // INIT disables the mailbox
    cur = req;
    mem_[kRegAlStatus] = cur;
    put_u16(&mem_[kRegAlCode], 0);
  } else {
    mem_[kRegAlStatus] = cur | 0x10;
    put_u16(&mem_[kRegAlCode], code);
  }
}

int Slave::logical(std::uint8_t cmd, std::uint32_t laddr, std::uint8_t* data, int len) {
  const bool can_read = cmd == 10 || cmd == 12;   // LRD, LRW
  const bool can_write = cmd == 11 || cmd == 12;  // LWR, LRW
  bool did_read = false, did_write = false;
  for (int f = 0; f < 8; ++f) {
    const std::uint8_t* r = &mem_[kRegFmmu + 16 * f];
    if (!(r[12] & 0x01)) continue;  // not active
    const std::uint32_t lstart = get_u32(r);
    const int llen = get_u16(r + 4);
    const int phys = get_u16(r + 8);
    const std::uint8_t type = r[11];
    const std::int64_t lo = std::max<std::int64_t>(lstart, laddr);
    const std::int64_t hi = std::min<std::int64_t>(std::int64_t(lstart) + llen, std::int64_t(laddr) + len);
    if (lo >= hi) continue;
    for (std::int64_t a = lo; a < hi; ++a) {
      const int p = phys + static_cast<int>(a - lstart);
      if (p >= kMemBytes) break;
      std::uint8_t& d = data[a - laddr];
      // The slave enables its process-data sync managers from SAFE-OP on: the ESC then
      // reads inputs and takes the outputs into SM2 and counts both in the working counter;
      // the application acts on the outputs in OP only (SAFE-OP keeps them safe; the master
      // sends valid outputs before it requests OP, ETG.1000.6). So a slave that falls back
      // from OP to SAFE-OP leaves the working counter full: only its AL status tells.
      if ((type & 0x01) && can_read && al_state() >= kSafeOp) { d = mem_[p]; did_read = true; }
      if ((type & 0x02) && can_write && al_state() >= kSafeOp) { mem_[p] = d; did_write = true; }
    }
  }
  return (did_read ? 1 : 0) + (did_write ? 2 : 0);
}

// ---------------------------------------------------------------------------------------------

namespace {
SiiSpec drive_sii(const Identity& id, int position) {
  SiiSpec s;
  s.identity = id;
  s.serial = 0x1000 + position;
  s.name = "S300/S400/S600/S700";
  s.mailbox = true;
  s.sms = {{0x1000, 128, 0x26, 1, 1}, {0x1080, 128, 0x22, 1, 2}, {0x1100, 0, 0x64, 1, 3}, {0x1180, 0, 0x20, 1, 4}};
  s.fmmus = {1, 2, 3, 0};
  return s;
}
std::uint32_t map_entry(std::uint16_t index, std::uint8_t sub, std::uint8_t bits) {
  return (std::uint32_t(index) << 16) | (std::uint32_t(sub) << 8) | bits;
}
}  // namespace

EmuDrive::EmuDrive(int position, bool last, const Identity& id, const DriveScaling& scaling, int joint,
                       Plant* plant, PlantInput* plant_in)
    : Slave(position, last, drive_sii(id, position)), id_(id), scaling_(scaling), joint_(joint),
      plant_(plant), plant_in_(plant_in) {
  pdo_maps_[0x1702] = {map_entry(0x606B, 0, 32), map_entry(0x6040, 0, 16)};  // velocity demand
  pdo_maps_[0x1703] = {map_entry(0x6074, 0, 16), map_entry(0x6040, 0, 16)};  // current setpoint
  pdo_maps_[0x1B03] = {map_entry(0x6064, 0, 32), map_entry(0x6077, 0, 16), map_entry(0x6041, 0, 16)};
}

EmuDrive::Layout EmuDrive::layout() const {
  Layout l;
  for (std::uint16_t p : rx_assign_)
    for (std::uint32_t e : pdo_maps_.at(p)) {
      const std::uint16_t idx = e >> 16;
      if (idx == 0x6074) l.off_torque = l.rx_bytes;
      if (idx == 0x6040) l.off_cw = l.rx_bytes;
      l.rx_bytes += (e & 0xFF) / 8;
    }
  for (std::uint16_t p : tx_assign_)
    for (std::uint32_t e : pdo_maps_.at(p)) {
      const std::uint16_t idx = e >> 16;
      if (idx == 0x6064) l.off_pos = l.tx_bytes;
      if (idx == 0x6077) l.off_cur = l.tx_bytes;
      if (idx == 0x6041) l.off_sw = l.tx_bytes;
      l.tx_bytes += (e & 0xFF) / 8;
    }
  return l;
}

std::uint16_t EmuDrive::check_transition(std::uint8_t from, std::uint8_t to) {
  if (const std::uint16_t c = Slave::check_transition(from, to)) return c;
  if (to == kSafeOp && from == kPreOp) {
    const Layout l = layout();
    if (sm_length(2) != l.rx_bytes || (l.rx_bytes && !sm_enabled(2))) return kAlInvalidOutputs;
    if (sm_length(3) != l.tx_bytes || (l.tx_bytes && !sm_enabled(3))) return kAlInvalidInputs;
  }
  return 0;
}

std::uint16_t EmuDrive::statusword() const {
  std::uint16_t s = 0;
  switch (state_) {
    case DriveState::NotReadyToSwitchOn: s = 0x0000; break;
    case DriveState::SwitchOnDisabled: s = 0x0040; break;
    case DriveState::ReadyToSwitchOn: s = 0x0031; break;
    case DriveState::SwitchedOn: s = 0x0033; break;
    case DriveState::OperationEnabled: s = 0x0037; break;
    case DriveState::QuickStopActive: s = 0x0017; break;
    case DriveState::FaultReactionActive: s = 0x001F; break;
    case DriveState::Fault: s = 0x0018; break;
  }
  return s | 0x0200;  // remote
}

void EmuDrive::apply_controlword(std::uint16_t cw) {
  const std::uint16_t prev = prev_cw_;
  const DriveState before = state_;
  step_controlword(cw);
  if (on_controlword && cw != prev) on_controlword(position(), cw, before, state_);
}

void EmuDrive::step_controlword(std::uint16_t cw) {
  const bool reset_edge = (cw & 0x80) && !(prev_cw_ & 0x80);
  prev_cw_ = cw;
  if (fault_ && state_ != DriveState::Fault && state_ != DriveState::FaultReactionActive) {
    state_ = DriveState::FaultReactionActive;
    return;
  }
  switch (state_) {
    case DriveState::FaultReactionActive: state_ = DriveState::Fault; return;
    case DriveState::Fault:
      if (reset_edge && !fault_persists_) { fault_ = false; state_ = DriveState::SwitchOnDisabled; }
      return;
    case DriveState::NotReadyToSwitchOn: state_ = DriveState::SwitchOnDisabled; return;
    default: break;
  }
  if (cw & 0x80) return;
  const bool disable_voltage = (cw & 0x02) == 0;
  const bool quick_stop = (cw & 0x06) == 0x02;
  switch (state_) {
    case DriveState::SwitchOnDisabled:
      if ((cw & 0x07) == 0x06) state_ = DriveState::ReadyToSwitchOn;
      break;
    case DriveState::ReadyToSwitchOn:
      if (disable_voltage || quick_stop) state_ = DriveState::SwitchOnDisabled;
      else if ((cw & 0x07) == 0x07) state_ = DriveState::SwitchedOn;
      break;
    case DriveState::SwitchedOn:
      if (disable_voltage || quick_stop) state_ = DriveState::SwitchOnDisabled;
      else if ((cw & 0x07) == 0x06) state_ = DriveState::ReadyToSwitchOn;
      else if ((cw & 0x0F) == 0x0F) state_ = DriveState::OperationEnabled;
      break;
    case DriveState::OperationEnabled:
      if (disable_voltage) state_ = DriveState::SwitchOnDisabled;
      else if (quick_stop) { state_ = DriveState::QuickStopActive; quick_stop_cycles_ = 0; }
      else if ((cw & 0x0F) == 0x07) state_ = DriveState::SwitchedOn;
      else if ((cw & 0x07) == 0x06) state_ = DriveState::ReadyToSwitchOn;
      break;
    case DriveState::QuickStopActive:
      if (disable_voltage || ++quick_stop_cycles_ >= 20) state_ = DriveState::SwitchOnDisabled;
      break;
    default: break;
  }
}

void EmuDrive::update_inputs() {
  const Layout l = layout();
  const PlantOutput o = plant_->output();
  std::uint8_t* tx = &mem_[sm_start(3)];
  if (sm_start(3) == 0 || sm_start(3) + l.tx_bytes > kMemBytes) return;
  if (l.off_pos >= 0) {
    // A non-finite angle from the world is its encoder drill (sim.faults.nan_encoders_s): an
    // integer position cannot be NaN, so the drive reports what a glitching encoder does, a jump
    // of half a motor turn, for that sample.
    std::int32_t pos = rad_to_increments(scaling_, std::isfinite(o.q_rad[joint_]) ? o.q_rad[joint_] : 0.0);
    if (std::isfinite(o.q_rad[joint_])) last_pos_ = pos;
    else pos = static_cast<std::int32_t>(static_cast<std::uint32_t>(last_pos_) +
                                         static_cast<std::uint32_t>(scaling_.increments_per_rev / 2));
    put_i32(tx + l.off_pos, pos);
  }
  if (l.off_cur >= 0) {
    const double pm = std::round(scaling_.sign * o.tau_Nm[joint_] / scaling_.nm_per_permille());
    put_i16(tx + l.off_cur, static_cast<std::int16_t>(std::clamp(pm, -32767.0, 32767.0)));
  }
  if (l.off_sw >= 0) put_u16(tx + l.off_sw, statusword());
}

void EmuDrive::take_outputs(double dt_s) {
  const Layout l = layout();
  if (al_state() != kOp) {
    // Outside OP the drive holds its outputs safe: no torque; a fault still shows.
    if (state_ == DriveState::OperationEnabled) state_ = DriveState::SwitchOnDisabled;
    if (fault_ && state_ != DriveState::Fault) state_ = DriveState::Fault;
    plant_in_->enabled[joint_] = false;
    plant_in_->tau_Nm[joint_] = 0.0;
    return;
  }
  const std::uint8_t* rx = &mem_[sm_start(2)];
  if (l.off_cw >= 0) apply_controlword(get_u16(rx + l.off_cw));
  const bool on = state_ == DriveState::OperationEnabled;
  plant_in_->enabled[joint_] = on;
  plant_in_->tau_Nm[joint_] = (on && l.off_torque >= 0) ? permille_to_torque(scaling_, get_i16(rx + l.off_torque)) : 0.0;
}

std::uint32_t EmuDrive::sdo_abort_or_read(std::uint16_t index, std::uint8_t sub, std::uint32_t& v, int& size) {
  auto list = [&](const std::vector<std::uint16_t>& a) -> std::uint32_t {
    if (sub == 0) { v = a.size(); size = 1; return 0; }
    if (sub > a.size()) return kAbortNoSubindex;
    v = a[sub - 1]; size = 2; return 0;
  };
  switch (index) {
    case 0x1000: if (sub) return kAbortNoSubindex; v = 0x00020192; size = 4; return 0;  // CiA 402 servo
    case 0x1018:
      size = 4;
      if (sub == 0) { v = 4; size = 1; return 0; }
      if (sub == 1) { v = id_.vendor; return 0; }
      if (sub == 2) { v = id_.product; return 0; }
      if (sub == 3) { v = 1; return 0; }
      if (sub == 4) { v = 0x1000 + position(); return 0; }
      return kAbortNoSubindex;
    case 0x1C00:
      if (sub > 4) return kAbortNoSubindex;
      v = sub == 0 ? 4 : sub; size = 1;  // SM0 mbx out, SM1 mbx in, SM2 outputs, SM3 inputs
      return 0;
    case 0x1C12: return list(rx_assign_);
    case 0x1C13: return list(tx_assign_);
    case 0x6041: if (sub) return kAbortNoSubindex; v = statusword(); size = 2; return 0;
    case 0x6064:
      if (sub) return kAbortNoSubindex;
      v = static_cast<std::uint32_t>(rad_to_increments(scaling_, plant_->output().q_rad[joint_])); size = 4; return 0;
    default: break;
  }
  auto it = pdo_maps_.find(index);
  if (it == pdo_maps_.end()) return kAbortNoObject;
  if (sub == 0) { v = it->second.size(); size = 1; return 0; }
  if (sub > it->second.size()) return kAbortNoSubindex;
  v = it->second[sub - 1]; size = 4;
  return 0;
}

std::uint32_t EmuDrive::sdo_write(std::uint16_t index, std::uint8_t sub, std::uint32_t v, int size) {
  if (index != 0x1C12 && index != 0x1C13) {
    std::uint32_t dummy; int sz;
    const std::uint32_t r = sdo_abort_or_read(index, sub, dummy, sz);
    return r ? r : kAbortReadOnly;
  }
  // PDO assignment: only in PRE-OP, sub 0 = count (0 clears), sub n = PDO index.
  if (al_state() != kPreOp) return kAbortState;
  auto& a = index == 0x1C12 ? rx_assign_ : tx_assign_;
  const std::uint16_t base = index == 0x1C12 ? 0x1600 : 0x1A00;
  if (sub == 0) {
    if (v > a.size() && v > 1) return kAbortValueRange;
    a.resize(std::min<std::size_t>(v, std::max<std::size_t>(a.size(), 1)));
    return 0;
  }
  if (sub > 1) return kAbortNoSubindex;  // one PDO per direction is all this drive takes
  const std::uint16_t pdo = v & 0xFFFF;
  if ((pdo & 0xFE00) != base || !pdo_maps_.count(pdo)) return kAbortValueRange;
  if (a.empty()) a.push_back(pdo); else a[0] = pdo;
  return 0;
}

int EmuDrive::handle_mailbox(const std::uint8_t* req, int len, std::uint8_t* resp, int cap) {
  // Mailbox header: length, address, channel/priority, type (low nibble; 3 = CoE) + counter.
  const int mlen = get_u16(req);
  const std::uint8_t type = req[5] & 0x0F;
  if (type != 0x03 || mlen < 10 || cap < 16) return 0;
  const std::uint8_t* coe = req + 6;
  const int service = get_u16(coe) >> 12;
  if (service != 2) return 0;  // SDO request only
  const std::uint8_t cmd = coe[2];
  const std::uint16_t index = get_u16(coe + 3);
  const std::uint8_t sub = coe[5];
  std::uint32_t abort = 0, value = 0;
  int size = 0;
  std::uint8_t rcmd = 0;
  if ((cmd & 0xE0) == 0x40) {  // upload request (ccs 2)
    if (cmd & 0x10) abort = kAbortCommand;  // complete access is not offered (SII CoE details)
    else abort = sdo_abort_or_read(index, sub, value, size);
    rcmd = static_cast<std::uint8_t>(0x43 | ((4 - size) << 2));  // expedited, size indicated
  } else if ((cmd & 0xE0) == 0x20) {  // download request (ccs 1)
    if (!(cmd & 0x02) || (cmd & 0x10)) abort = kAbortCommand;  // expedited only
    else {
      const int n = (cmd & 0x01) ? 4 - ((cmd >> 2) & 0x03) : 4;
      value = get_u32(coe + 6);
      if (n < 4) value &= (1u << (8 * n)) - 1;
      abort = sdo_write(index, sub, value, n);
    }
    rcmd = 0x60;
    value = 0;
  } else {
    abort = kAbortCommand;
  }
  std::memset(resp, 0, 16);
  put_u16(resp, 10);
  resp[5] = static_cast<std::uint8_t>(0x03 | (req[5] & 0x70));
  put_u16(resp + 6, 3u << 12);  // SDO response
  resp[8] = abort ? 0x80 : rcmd;
  put_u16(resp + 9, index);
  resp[11] = sub;
  put_u32(resp + 12, abort ? abort : value);
  return 16;
}

// ---------------------------------------------------------------------------------------------

namespace {
SiiSpec imu_sii(const Identity& id) {
  SiiSpec s;
  s.identity = id;
  s.name = "imu to ethercat";
  s.sms = {{0x1000, 0, 0x64, 0, 3}, {0x1200, 28, 0x20, 1, 4}};
  s.fmmus = {2, 0xFF};
  SiiSpec::Pdo p{0x1A00, 1, {}};
  for (std::uint8_t i = 1; i <= 7; ++i) p.entries.push_back({0x0006, i, 32});
  s.txpdos.push_back(p);
  return s;
}
}  // namespace

EmuImu::EmuImu(int position, bool last, const Identity& id, const Plant* plant)
    : Slave(position, last, imu_sii(id)), plant_(plant) {}

void EmuImu::update_inputs() {
  if (sm_start(1) == 0 || sm_start(1) + 28 > kMemBytes) return;
  const PlantOutput o = plant_->output();
  ImuInputs in;
  for (int i = 0; i < 3; ++i) {
    in.acc[i] = static_cast<float>(o.acc_mps2[i]);
    in.gyro[i] = static_cast<float>(o.gyro_radps[i]);
  }
  // The board's counter counts the samples its sensor delivered (a sample that never reached
  // the board leaves it, and the values, as they were); a stall freezes it.
  if (!stalled_) counter_ = kCounterBase + o.imu_samples;
  in.counter = counter_;
  pack(ImuLayout{}, in, &mem_[sm_start(1)]);
}

void EmuImu::take_outputs(double) {}

// ---------------------------------------------------------------------------------------------

bool Bus::process(std::uint8_t* frame, int len, double dt_s) {
  if (len < 16 || frame[12] != 0x88 || frame[13] != 0xA4) return false;
  const std::uint16_t hdr = get_u16(frame + 14);
  if ((hdr >> 12) != 1) return false;  // EtherCAT commands
  const int end = std::min(len, 16 + (hdr & 0x07FF));
  // First pass: is there process data in this frame (and nothing but it and register reads
  // without side effects: the master's AL status reads travel with the process data)?
  bool pd = false, only_logical = true;
  for (int p = 16; p + 12 <= end;) {
    const std::uint8_t cmd = frame[p];
    const int dlen = get_u16(frame + p + 6) & 0x07FF;
    const bool reg_read = (cmd == 1 || cmd == 4 || cmd == 7) && get_u16(frame + p + 4) + dlen <= 0x0400;
    if (cmd >= 10 && cmd <= 12) pd = true; else if (!reg_read) only_logical = false;
    if (!(get_u16(frame + p + 6) & 0x8000)) break;
    p += 10 + dlen + 2;
  }
  if (pd && only_logical && between) {
    // Outputs first (on a scratch copy: the slaves' memory takes the master's outputs), the
    // plant, then the real pass reads the inputs it produced. Logical datagrams have no other
    // side effects, so the second pass only rewrites the same outputs.
    std::uint8_t scratch[2048];
    if (len <= static_cast<int>(sizeof scratch)) {
      std::memcpy(scratch, frame, static_cast<std::size_t>(len));
      datagrams(scratch, end);
      for (auto& s : slaves) s->take_outputs(dt_s);
      between();
      for (auto& s : slaves) s->update_inputs();
      datagrams(frame, end);
      ++pd_frames;
      frame[6] |= 0x02;
      return true;
    }
  }
  if (pd) for (auto& s : slaves) s->update_inputs();
  datagrams(frame, end);
  if (pd) {
    for (auto& s : slaves) s->take_outputs(dt_s);
    ++pd_frames;
  }
  // The frame went through the ring: a real ESC marks the source MAC as locally administered.
  frame[6] |= 0x02;
  return true;
}

void Bus::datagrams(std::uint8_t* frame, int end) {
  for (int p = 16; p + 12 <= end;) {
    const std::uint8_t cmd = frame[p];
    std::uint16_t adp = get_u16(frame + p + 2);
    const std::uint16_t ado = get_u16(frame + p + 4);
    const std::uint16_t lenf = get_u16(frame + p + 6);
    const int dlen = lenf & 0x07FF;
    if (p + 10 + dlen + 2 > end) break;
    std::uint8_t* data = frame + p + 10;
    std::uint16_t wkc = get_u16(data + dlen);
    std::uint8_t in[0x800];  // read-write datagrams: the data as it arrived (dlen < 0x800)
    for (auto& s : slaves) {
      switch (cmd) {
        case 1: case 2: case 3: {  // APRD, APWR, APRW: addressed when ADP reaches 0
          const bool me = adp == 0;
          ++adp;
          if (!me) break;
          if (cmd == 1) { s->read(ado, data, dlen, false); wkc += 1; }
          else if (cmd == 2) { s->write(ado, data, dlen); wkc += 1; }
          else { std::memcpy(in, data, dlen); s->read(ado, data, dlen, false); s->write(ado, in, dlen); wkc += 3; }
          break;
        }
        case 4: case 5: case 6: {  // FPRD, FPWR, FPRW: configured station address
          if (s->station_address() != adp) break;
          if (cmd == 4) { s->read(ado, data, dlen, false); wkc += 1; }
          else if (cmd == 5) { s->write(ado, data, dlen); wkc += 1; }
          else { std::memcpy(in, data, dlen); s->read(ado, data, dlen, false); s->write(ado, in, dlen); wkc += 3; }
          break;
        }
        case 7: s->read(ado, data, dlen, true); wkc += 1; ++adp; break;   // BRD: OR of all
        case 8: s->write(ado, data, dlen); wkc += 1; ++adp; break;        // BWR
        case 9: { std::memcpy(in, data, dlen); s->read(ado, data, dlen, true); s->write(ado, in, dlen); wkc += 3; ++adp; break; }
        case 10: case 11: case 12:
          wkc += s->logical(cmd, get_u32(frame + p + 2), data, dlen);
          break;
        case 13: case 14: {  // ARMW, FRMW: the addressed slave reads, the others write
          const bool me = cmd == 13 ? adp == 0 : s->station_address() == adp;
          if (cmd == 13) ++adp;
          if (me) s->read(ado, data, dlen, false); else s->write(ado, data, dlen);
          wkc += 1;
          break;
        }
        default: break;  // NOP
      }
    }
    if (cmd >= 1 && cmd <= 3) put_u16(frame + p + 2, adp);
    if (cmd >= 7 && cmd <= 9) put_u16(frame + p + 2, adp);
    put_u16(data + dlen, wkc);
    if (!(lenf & 0x8000)) break;
    p += 10 + dlen + 2;
  }
}

}  // namespace reflex::ethercat::emu
