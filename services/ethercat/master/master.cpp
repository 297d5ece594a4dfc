#include "master.h"

#include <fcntl.h>
#include <net/if.h>
#include <poll.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

extern "C" {
#include "ethercat.h"
// Defined (not static) in SOEM's Linux nicdrv.c, not declared in its header: one read of the
// socket, the frame stored by its index.
int ecx_inframe(ecx_portt* port, uint8 idx, int stacknumber);
}

namespace reflex::ethercat {

// SOEM's context with the storage it points to (EC_VER2: no globals). Allocated once at
// construction; the cycle uses it without allocating.
struct Master::Impl {
  ecx_portt port{};
  ec_slavet slaves[EC_MAXSLAVE]{};
  int slavecount = 0;
  ec_groupt groups[EC_MAXGROUP]{};
  uint8 esibuf[EC_MAXEEPBUF]{};
  uint32 esimap[EC_MAXEEPBITMAP]{};
  ec_eringt elist{};
  ec_idxstackT idxstack{};
  boolean ecaterror = FALSE;
  int64 dctime = 0;
  ec_SMcommtypet smcommtype[EC_MAX_MAPT]{};
  ec_PDOassignt pdoassign[EC_MAX_MAPT]{};
  ec_PDOdesct pdodesc[EC_MAX_MAPT]{};
  ec_eepromSMt eepsm{};
  ec_eepromFMMUt eepfmmu{};
  ecx_contextt ctx{};
  alignas(8) std::uint8_t iomap[4096]{};
  const HardwareConfig* cfg = nullptr;
  std::vector<std::string> sdo_errors;
  bool open = false;

  Impl() {
    ctx.port = &port;
    ctx.slavelist = slaves;
    ctx.slavecount = &slavecount;
    ctx.maxslave = EC_MAXSLAVE;
    ctx.grouplist = groups;
    ctx.maxgroup = EC_MAXGROUP;
    ctx.esibuf = esibuf;
    ctx.esimap = esimap;
    ctx.esislave = 0;
    ctx.elist = &elist;
    ctx.idxstack = &idxstack;
    ctx.ecaterror = &ecaterror;
    ctx.DCtime = &dctime;
    ctx.SMcommtype = smcommtype;
    ctx.PDOassign = pdoassign;
    ctx.PDOdesc = pdodesc;
    ctx.eepSM = &eepsm;
    ctx.eepFMMU = &eepfmmu;
    ctx.manualstatechange = 0;
    ctx.userdata = this;
  }
};

namespace {

double monotonic_s() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

// al_state_text, with the number of a state it does not know (start-up messages).
std::string al_state_name(uint16 s) {
  const std::string t = al_state_text(s);
  return t == "unknown" ? "state " + std::to_string(s & 0x0F) : t;
}

// Called by SOEM in PRE-OP before it reads the mapping: the PDO assignment of the config
// (0x1C12 outputs, 0x1C13 inputs; sub 0 cleared, sub 1 written, sub 0 = 1).
int assign_pdos(ecx_contextt* ctx, uint16 slave) {
  auto* impl = static_cast<Master::Impl*>(ctx->userdata);
  for (const auto& d : impl->cfg->drives) {
    if (d.position != slave) continue;
    struct { uint16 obj; uint16 pdo; } assign[2] = {{0x1C12, d.rx.index}, {0x1C13, d.tx.index}};
    for (const auto& a : assign) {
      const uint8 zero = 0, one = 1;
      const uint16 pdo = htoes(a.pdo);
      int wkc = ecx_SDOwrite(ctx, slave, a.obj, 0, FALSE, sizeof zero, &zero, EC_TIMEOUTRXM);
      if (wkc > 0) wkc = ecx_SDOwrite(ctx, slave, a.obj, 1, FALSE, sizeof pdo, &pdo, EC_TIMEOUTRXM);
      if (wkc > 0) wkc = ecx_SDOwrite(ctx, slave, a.obj, 0, FALSE, sizeof one, &one, EC_TIMEOUTRXM);
      if (wkc <= 0) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "position %d (%s): writing 0x%04X := {0x%04X} over CoE failed: %s", slave,
                      d.name.c_str(), a.obj, a.pdo,
                      ecx_iserror(ctx) ? ecx_elist2string(ctx) : "no answer");
        impl->sdo_errors.push_back(buf);
        return 0;
      }
    }
  }
  return 1;
}

}  // namespace

const char* al_state_text(std::uint16_t s) {
  switch (s & 0x0F) {
    case EC_STATE_INIT: return "INIT";
    case EC_STATE_PRE_OP: return "PRE-OP";
    case EC_STATE_BOOT: return "BOOT";
    case EC_STATE_SAFE_OP: return "SAFE-OP";
    case EC_STATE_OPERATIONAL: return "OP";
    default: return "unknown";
  }
}

const char* al_code_text(std::uint16_t code) { return ec_ALstatuscode2string(code); }

Master::Master(HardwareConfig cfg) : impl_(std::make_unique<Impl>()), cfg_(std::move(cfg)) {
  impl_->cfg = &cfg_;
  for (auto& s : seq_) s = DriveSequencer(3, 10);
}

Master::~Master() { stop(); }

void Master::stop() {
  if (!impl_->open) return;
  auto& ctx = impl_->ctx;
  if (running_) {
    impl_->slaves[0].state = EC_STATE_INIT;
    ecx_writestate(&ctx, 0);
  }
  ecx_close(&ctx);
  impl_->open = false;
  running_ = false;
}

void Master::start(const std::string& interface) {
  const std::string ifname = interface.empty() ? cfg_.interface : interface;
  auto& ctx = impl_->ctx;
  if (if_nametoindex(ifname.c_str()) == 0)
    throw MasterError("EtherCAT: no network interface '" + ifname + "' (bus.interface in " + cfg_.file + ")");
  if (ecx_init(&ctx, ifname.c_str()) <= 0)
    throw MasterError("EtherCAT: cannot open interface '" + ifname + "' (raw socket; needs CAP_NET_RAW)");
  impl_->open = true;
  auto fail = [&](const std::string& msg) {
    stop();
    throw MasterError("EtherCAT on " + ifname + ": " + msg);
  };

  const int n = ecx_config_init(&ctx, FALSE);
  if (n <= 0) fail("no slaves answer (expected " + std::to_string(cfg_.slave_count()) + ", " + cfg_.file + ")");

  // Identities before anything else is configured: a wrong drive must not get a mapping.
  found_.clear();
  for (int i = 1; i <= impl_->slavecount; ++i)
    found_.push_back({i, {impl_->slaves[i].eep_man, impl_->slaves[i].eep_id}, impl_->slaves[i].name});
  const auto errs = check_identities(cfg_, found_);
  if (!errs.empty()) {
    std::string msg = "the bus is not the one in " + cfg_.file + "; refusing to start:";
    for (const auto& e : errs) msg += "\n  " + e;
    // Leave the slaves in INIT.
    impl_->slaves[0].state = EC_STATE_INIT;
    ecx_writestate(&ctx, 0);
    fail(msg);
  }

  // PRE-OP: mailboxes up; the PDO assignment is written when SOEM maps (PO2SOconfigx).
  if (ecx_statecheck(&ctx, 0, EC_STATE_PRE_OP, EC_TIMEOUTSTATE) != EC_STATE_PRE_OP) {
    ecx_readstate(&ctx);
    std::string msg = "not every slave reached PRE-OP:";
    for (int i = 1; i <= impl_->slavecount; ++i)
      if ((impl_->slaves[i].state & 0x0F) != EC_STATE_PRE_OP)
        msg += "\n  position " + std::to_string(i) + ": " + al_state_name(impl_->slaves[i].state) + ", AL status code " +
               std::to_string(impl_->slaves[i].ALstatuscode) + " (" + ec_ALstatuscode2string(impl_->slaves[i].ALstatuscode) + ")";
    fail(msg);
  }
  for (const auto& d : cfg_.drives) impl_->slaves[d.position].PO2SOconfigx = assign_pdos;
  impl_->sdo_errors.clear();
  const int iomap_bytes = ecx_config_map_group(&ctx, impl_->iomap, 0);
  if (!impl_->sdo_errors.empty()) {
    std::string msg = "PDO assignment failed:";
    for (const auto& e : impl_->sdo_errors) msg += "\n  " + e;
    fail(msg);
  }
  if (iomap_bytes <= 0 || iomap_bytes > static_cast<int>(sizeof impl_->iomap))
    fail("process image of " + std::to_string(iomap_bytes) + " bytes (room for " + std::to_string(sizeof impl_->iomap) + ")");
  // Mapped sizes against the config's layouts.
  std::string sizes;
  auto check_size = [&](int pos, const std::string& name, int out_bytes, int in_bytes) {
    const auto& s = impl_->slaves[pos];
    if (static_cast<int>(s.Obytes) != out_bytes || static_cast<int>(s.Ibytes) != in_bytes)
      sizes += "\n  position " + std::to_string(pos) + " (" + name + "): expected " + std::to_string(out_bytes) +
               " output and " + std::to_string(in_bytes) + " input bytes, mapped " + std::to_string(s.Obytes) + " and " +
               std::to_string(s.Ibytes);
  };
  for (const auto& d : cfg_.drives) check_size(d.position, d.name, d.layout.rx_bytes, d.layout.tx_bytes);
  check_size(cfg_.imu.position, cfg_.imu.name, 0, cfg_.imu.layout.tx_bytes);
  if (!sizes.empty()) fail("process data does not match " + cfg_.file + ":" + sizes);

  // SAFE-OP (requested by the mapping), then OP with process data running.
  auto wait_state = [&](uint16 want, const std::string& what) {
    if (ecx_statecheck(&ctx, 0, want, EC_TIMEOUTSTATE) == want) return;
    ecx_readstate(&ctx);
    std::string msg = "not every slave reached " + what + ":";
    for (int i = 1; i <= impl_->slavecount; ++i)
      if ((impl_->slaves[i].state & 0x0F) != want)
        msg += "\n  position " + std::to_string(i) + ": " + al_state_name(impl_->slaves[i].state) + ", AL status code " +
               std::to_string(impl_->slaves[i].ALstatuscode) + " (" + ec_ALstatuscode2string(impl_->slaves[i].ALstatuscode) + ")";
    fail(msg);
  };
  wait_state(EC_STATE_SAFE_OP, "SAFE-OP");
  expected_wkc_ = impl_->groups[0].outputsWKC * 2 + impl_->groups[0].inputsWKC;
  std::memset(impl_->iomap, 0, sizeof impl_->iomap);
  impl_->slaves[0].state = EC_STATE_OPERATIONAL;
  ecx_send_processdata(&ctx);
  ecx_receive_processdata(&ctx, EC_TIMEOUTRET);
  ecx_writestate(&ctx, 0);
  for (int k = 0; k < 200; ++k) {
    ecx_send_processdata(&ctx);
    ecx_receive_processdata(&ctx, EC_TIMEOUTRET);
    if (ecx_statecheck(&ctx, 0, EC_STATE_OPERATIONAL, 5000) == EC_STATE_OPERATIONAL) break;
  }
  wait_state(EC_STATE_OPERATIONAL, "OP");
  running_ = true;
  for (auto& s : seq_) s.request(DriveRequest::Disable);
  have_counter_ = false;
  counter_same_ = 0;
  have_q_ = false;
  last_good_s_ = monotonic_s();
}

namespace {

std::int64_t mono_ns() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1000000000LL + t.tv_nsec;
}

// Waits up to timeout_us for the frame of `idx` without SOEM's blocking read: SOEM's socket has
// SO_RCVTIMEO = 1 us, which the kernel rounds up to a timer tick (4 ms at HZ=250), and its
// receive loop reads more than once, so a lost frame cost 10-12 ms (docs/ethercat.md,
// "Findings"). Here the socket is only read when ppoll() says a frame (or an error) is there,
// so the read never blocks and a lost frame costs the timeout. The socket itself stays as SOEM
// set it up (its own start-up exchanges keep their timing).
int wait_frame(ecx_portt& port, uint8 idx, int timeout_us) {
  const std::int64_t deadline = mono_ns() + static_cast<std::int64_t>(timeout_us) * 1000;
  pollfd p{port.sockhandle, POLLIN, 0};
  for (;;) {
    const std::int64_t left = std::max<std::int64_t>(0, deadline - mono_ns());
    timespec ts{static_cast<time_t>(left / 1000000000LL), static_cast<long>(left % 1000000000LL)};
    const int r = ppoll(&p, 1, &ts, nullptr);
    if (r > 0) {
      const int w = ecx_inframe(&port, idx, 0);  // readable: does not wait
      if (w > EC_NOFRAME) return w;
      continue;  // another frame (a late one), or a socket error now cleared
    }
    if (r == 0 || left == 0) return EC_NOFRAME;
  }
}

}  // namespace

BusInputs Master::exchange(const std::array<DriveOutputs, kNumDrives>& out) {
  BusInputs in;
  auto& port = impl_->port;
  const ec_groupt& g = impl_->groups[0];
  for (const auto& d : cfg_.drives) pack(d.layout, out[d.joint], impl_->slaves[d.position].outputs);
  // One frame: the process image (LRW over the group's logical window, as SOEM's own
  // send_processdata builds it) and, behind it, each slave's AL status and code (FPRD 0x0130,
  // 6 bytes), so a slave out of OP is seen in the cycle it happens.
  const uint16 len = static_cast<uint16>(g.Obytes + g.Ibytes);
  const uint8 idx = ecx_getindex(&port);
  ecx_setupdatagram(&port, &port.txbuf[idx], EC_CMD_LRW, idx, LO_WORD(g.logstartaddr), HI_WORD(g.logstartaddr), len,
                    impl_->iomap);
  const int n = impl_->slavecount;
  std::array<uint16, kMaxSlaves> al_off{};
  std::uint8_t zero[6] = {};
  for (int i = 1; i <= n && i <= kMaxSlaves; ++i)
    al_off[i - 1] = ecx_adddatagram(&port, &port.txbuf[idx], EC_CMD_FPRD, idx, i < n && i < kMaxSlaves,
                                    impl_->slaves[i].configadr, ECT_REG_ALSTAT, sizeof zero, zero);
  int w = EC_NOFRAME;
  if (ecx_outframe_red(&port, idx) >= 0) w = wait_frame(port, idx, kReceiveTimeout_us);
  if (w > EC_NOFRAME) {
    const std::uint8_t* rx = port.rxbuf[idx];
    std::memcpy(impl_->iomap, rx + EC_HEADERSIZE, len);
    in.wkc = rx[EC_HEADERSIZE + len] | (rx[EC_HEADERSIZE + len + 1] << 8);
    for (int i = 1; i <= n && i <= kMaxSlaves; ++i) {
      const std::uint8_t* a = rx + al_off[i - 1];
      AlStatus& st = in.al[i - 1];
      st.status = static_cast<std::uint16_t>(a[0] | (a[1] << 8));
      st.code = static_cast<std::uint16_t>(a[4] | (a[5] << 8));
      st.answered = (a[6] | (a[7] << 8)) == 1;
    }
  }
  ecx_setbufstat(&port, idx, EC_BUF_EMPTY);
  for (const auto& d : cfg_.drives) in.drives[d.joint] = unpack_drive(d.layout, impl_->slaves[d.position].inputs);
  in.imu = unpack_imu(cfg_.imu.layout, impl_->slaves[cfg_.imu.position].inputs);
  return in;
}

void Master::request(DriveRequest r) {
  if (r == DriveRequest::Enable) {
    watchdog_ = false;
    overspeed_ = {};
    last_good_s_ = monotonic_s();
  }
  for (auto& s : seq_) s.request(r);
  // A stop goes out with the very next frame: the controlwords chosen in the last cycle (an
  // enable, or a fault reset of a drive that just faulted) must not be sent once more.
  if (r == DriveRequest::QuickStop || r == DriveRequest::Disable)
    cw_.fill(r == DriveRequest::QuickStop ? cw::kQuickStop : cw::kDisableVoltage);
}

JointSample Master::cycle(const std::array<double, kNumDrives>& tau_Nm) {
  std::array<DriveOutputs, kNumDrives> out{};
  JointSample s;
  for (int j = 0; j < kNumDrives; ++j) {
    const auto& d = cfg_.drives[j];
    out[j].controlword = cw_[j];
    bool sat = false;
    out[j].torque_permille = seq_[j].torque_allowed() ? torque_to_permille(d.scaling, tau_Nm[j], &sat) : 0;
    s.saturated[j] = sat;
  }
  const BusInputs in = exchange(out);
  s.wkc = in.wkc;
  s.ok = in.wkc == expected_wkc_;
  if (in.wkc >= 0)
    for (int i = 1; i <= impl_->slavecount && i <= kMaxSlaves; ++i)
      if (!in.al[i - 1].op()) {
        s.al_position = i;
        s.al = in.al[i - 1];
        break;
      }
  s.torque_enabled = true;
  for (int j = 0; j < kNumDrives; ++j) {
    const auto& d = cfg_.drives[j];
    // A lost frame tells nothing about the drive: keep the sequencer where it is.
    if (s.ok) cw_[j] = seq_[j].step(in.drives[j].statusword);
    s.state[j] = seq_[j].state();
    s.q_rad[j] = increments_to_rad(d.scaling, in.drives[j].position_increments);
    s.tau_measured_Nm[j] = permille_to_torque(d.scaling, in.drives[j].current_permille);
    s.torque_enabled = s.torque_enabled && seq_[j].torque_allowed();
  }
  s.imu = scale_imu(cfg_.imu, in.imu);
  if (s.ok) {
    s.imu_fresh = !have_counter_ || in.imu.counter != last_counter_;
    counter_same_ = s.imu_fresh ? 0 : counter_same_ + 1;
    last_counter_ = in.imu.counter;
    have_counter_ = true;
  }
  s.imu_stalled = counter_same_ >= cfg_.imu.counter_stall_cycles;

  // Watchdog: wall time since the last good exchange (lost cycles can take far longer than a
  // cycle each). Overspeed: position difference per cycle against each drive's limit.
  const double now = monotonic_s();
  if (s.ok) last_good_s_ = now;
  if (!watchdog_ && now - last_good_s_ >= cfg_.watchdog_s) {
    watchdog_ = true;
    for (auto& q : seq_) q.request(DriveRequest::QuickStop);
    cw_.fill(cw::kQuickStop);
  }
  if (s.ok) {
    for (int j = 0; j < kNumDrives; ++j) {
      s.step_rad[j] = have_q_ ? s.q_rad[j] - q_prev_[j] : 0.0;
      s.step_exceeded[j] = have_q_ && std::abs(s.step_rad[j]) > cfg_.drives[j].speed_limit_radps * cfg_.cycle_time_s;
      if (s.step_exceeded[j] && !overspeed_[j]) {
        overspeed_[j] = true;
        for (auto& q : seq_) q.request(DriveRequest::QuickStop);
        cw_.fill(cw::kQuickStop);
      }
      q_prev_[j] = s.q_rad[j];
    }
    have_q_ = true;
  } else {
    have_q_ = false;
  }
  s.watchdog_expired = watchdog_;
  s.overspeed = overspeed_;
  return s;
}

}  // namespace reflex::ethercat
