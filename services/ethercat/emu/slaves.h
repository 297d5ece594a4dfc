// Emulated EtherCAT slaves as the bench's master sees them on the wire: ESC registers
// (station address, DL status, AL control/status, SII EEPROM interface, sync managers, FMMUs),
// the AL state machine INIT -> PRE-OP -> SAFE-OP -> OP, a CoE mailbox with expedited SDO
// upload/download (the drives' object dictionary: 0x1018, 0x1C00, 0x1C12/0x1C13, PDO mappings,
// CiA 402 objects), FMMU-mapped process data and the working counter. Written from the
// EtherCAT specification's register map (ETG.1000), not from any slave stack.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "plant.h"
#include "reflex/ethercat/cia402.h"
#include "reflex/ethercat/hardware_config.h"

namespace reflex::ethercat::emu {

enum AlState : std::uint8_t { kInit = 1, kPreOp = 2, kBoot = 3, kSafeOp = 4, kOp = 8 };

// SII (slave information interface) image, in 16-bit words, built from identity and layout.
struct SiiSpec {
  Identity identity;
  std::uint32_t revision = 1;
  std::uint32_t serial = 0;
  std::string name;
  bool mailbox = false;               // CoE mailbox on SM0/SM1
  std::uint16_t mbx_out = 0x1000, mbx_in = 0x1080, mbx_len = 128;
  struct Sm { std::uint16_t start, length; std::uint8_t control, enable, type; };
  std::vector<Sm> sms;
  std::vector<std::uint8_t> fmmus;    // FMMU usage: 1 outputs, 2 inputs, 3 SM status
  // TxPDOs described in the SII (for slaves without CoE): index, SM, entries.
  struct Pdo { std::uint16_t index; std::uint8_t sm; std::vector<PdoEntry> entries; };
  std::vector<Pdo> txpdos;
};
std::vector<std::uint16_t> build_sii(const SiiSpec& s);

class Slave {
 public:
  static constexpr int kMemBytes = 0x2000;  // registers + 4 KB process RAM
  Slave(int position, bool last_on_bus, const SiiSpec& sii);
  virtual ~Slave() = default;

  int position() const { return position_; }
  std::uint16_t station_address() const;
  std::uint8_t al_state() const { return mem_[0x130] & 0x0F; }

  // Register/memory access of one addressed datagram (bounded to the memory).
  void read(std::uint16_t ado, std::uint8_t* dst, int len, bool or_into);
  void write(std::uint16_t ado, const std::uint8_t* src, int len);
  // Logical (FMMU) access; returns the working counter increment (1 read, 2 write, 3 both).
  int logical(std::uint8_t cmd, std::uint32_t laddr, std::uint8_t* data, int len);

  // Fault injection: the slave leaves its state for `state` (lower) on its own, with the AL
  // error flag and `code` (the master reads both from 0x0130 / 0x0134).
  void fall_back(std::uint8_t state, std::uint16_t code);

  // Process data hooks around one frame with logical datagrams.
  virtual void update_inputs() {}
  virtual void take_outputs(double dt_s) {}

 protected:
  // Returns an AL status code (0 = accepted) for the transition to `to`.
  virtual std::uint16_t check_transition(std::uint8_t from, std::uint8_t to);
  // CoE: handles the request in `req` (mailbox header included), writes the reply to `resp`;
  // returns the reply's length (0 = no reply).
  virtual int handle_mailbox(const std::uint8_t* req, int len, std::uint8_t* resp, int cap) { return 0; }
  std::uint16_t sm_start(int n) const;
  std::uint16_t sm_length(int n) const;
  bool sm_enabled(int n) const;

  std::array<std::uint8_t, kMemBytes> mem_{};

 private:
  void al_control(std::uint16_t v);
  void eeprom_command();
  int position_;
  bool last_;
  std::vector<std::uint16_t> sii_;
  bool has_mailbox_;
  bool mbx_in_full_ = false;
};

// A Kollmorgen S300/S700 as far as the master sees it: CiA 402 device with the current-control
// PDOs, default assignment 0x1C12 = {0x1702} (velocity), so the master must assign 0x1703.
class EmuDrive : public Slave {
 public:
  EmuDrive(int position, bool last, const Identity& id, const DriveScaling& scaling, int joint,
             Plant* plant, PlantInput* plant_in);
  void update_inputs() override;
  void take_outputs(double dt_s) override;

  void inject_fault(bool persist) { fault_ = true; fault_persists_ = persist; }
  // Called when the controlword taken from the outputs changes (the emulator logs quick stops
  // with its sample time): bus position, the new controlword, the state before and after.
  std::function<void(int, std::uint16_t, DriveState, DriveState)> on_controlword;
  void clear_fault() { fault_persists_ = false; }
  DriveState state() const { return state_; }

 protected:
  std::uint16_t check_transition(std::uint8_t from, std::uint8_t to) override;
  int handle_mailbox(const std::uint8_t* req, int len, std::uint8_t* resp, int cap) override;

 private:
  struct Layout { int rx_bytes = 0, tx_bytes = 0, off_torque = -1, off_cw = -1, off_pos = -1, off_cur = -1, off_sw = -1; };
  Layout layout() const;
  std::uint32_t sdo_abort_or_read(std::uint16_t index, std::uint8_t sub, std::uint32_t& value, int& size);
  std::uint32_t sdo_write(std::uint16_t index, std::uint8_t sub, std::uint32_t value, int size);
  std::uint16_t statusword() const;
  void apply_controlword(std::uint16_t cw);
  void step_controlword(std::uint16_t cw);

  Identity id_;
  DriveScaling scaling_;
  int joint_;
  Plant* plant_;
  PlantInput* plant_in_;
  std::map<std::uint16_t, std::vector<std::uint32_t>> pdo_maps_;  // PDO index -> entries (idx<<16|sub<<8|bits)
  std::vector<std::uint16_t> rx_assign_{0x1702}, tx_assign_{0x1B03};
  DriveState state_ = DriveState::SwitchOnDisabled;
  std::uint16_t prev_cw_ = 0;
  bool fault_ = false, fault_persists_ = false;
  int quick_stop_cycles_ = 0;
  std::int32_t last_pos_ = 0;  // the last plausible position sent [increments]
};

// The EasyCAT IMU: no mailbox, TxPDO 0x1A00 on SM1 described in its SII.
class EmuImu : public Slave {
 public:
  EmuImu(int position, bool last, const Identity& id, const Plant* plant);
  void update_inputs() override;
  void take_outputs(double dt_s) override;
  void set_stalled(bool s) { stalled_ = s; }

 private:
  // The board counts from power-up, not from the master's start: no sample number in it.
  static constexpr std::uint32_t kCounterBase = 7000;
  const Plant* plant_;
  std::uint32_t counter_ = kCounterBase;
  bool stalled_ = false;
};

// The line of slaves behind the master's port, in bus order.
class Bus {
 public:
  // Processes one EtherCAT frame (Ethernet header included) in place; false if not EtherCAT.
  bool process(std::uint8_t* frame, int len, double dt_s);
  std::vector<std::unique_ptr<Slave>> slaves;
  std::uint64_t pd_frames = 0;
  // If set: a process-data frame of logical datagrams only is answered after the outputs were
  // taken and this ran (the plant steps on the frame's torques, and the same frame carries the
  // result back); otherwise the inputs are latched as the frame arrives, before the outputs act.
  std::function<void()> between;

 private:
  void datagrams(std::uint8_t* frame, int end);
};

}  // namespace reflex::ethercat::emu
