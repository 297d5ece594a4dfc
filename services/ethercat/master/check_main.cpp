// reflex-ethercat-check: brings the bus of a hardware config up to OP, checks identities and
// mapping, enables the drives and runs N cycles with a constant torque, then prints what it saw
// (one `key value` per line). Exit 0 when every cycle came back with the expected working
// counter, 1 when some did not, 2 on a config error, 3 when the bus does not come up.
#include <time.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "master.h"
#include "reflex/config/yaml_reader.h"
#include "reflex/service/cli.h"

using namespace reflex::ethercat;

int main(int argc, char** argv) {
  std::string config, interface;
  long cycles = 1000;
  double torque = 0.0;
  bool paced = true;
  reflex::cli::Parser p("reflex-ethercat-check",
                        "Brings the EtherCAT bus up to OP (identities checked), enables the drives, runs N cycles at\n"
                        "the config's cycle time (--unpaced: back to back) with NM on every joint, prints the result\n"
                        "(one `key value` per line). Exit 0 when every cycle came back with the expected working\n"
                        "counter, 1 when some did not, 2 on a config error, 3 when the bus does not come up.");
  bool unpaced = false;
  long long n_cycles = cycles;
  p.text("config", "FILE", "hardware config (config/hardware/*.yaml), required", &config)
      .text("interface", "IF", "network interface (default: the config's bus.interface)", &interface)
      .integer("cycles", "N", "cycles to run (default 1000)", &n_cycles, 1, 1000000000)
      .number("torque", "NM", "constant torque on every joint (default 0)", &torque, -1e3, 1e3)
      .option("unpaced", "cycles back to back instead of at the config's cycle time", &unpaced);
  p.parse_or_exit(argc, argv);
  cycles = static_cast<long>(n_cycles);
  paced = !unpaced;
  const HardwareConfig cfg = reflex::cli::load_or_exit<reflex::config::ConfigError>(
      "reflex-ethercat-check", [&] { return load_hardware(config); });
  Master m(cfg);
  try {
    m.start(interface);
  } catch (const MasterError& e) {
    std::fprintf(stderr, "reflex-ethercat-check: %s\n", e.what());
    return 3;
  }
  for (const auto& f : m.found())
    std::printf("slave %d vendor %s product %s name %s\n", f.position, hex32(f.identity.vendor).c_str(),
                hex32(f.identity.product).c_str(), f.name.c_str());
  std::printf("state OP\nexpected_wkc %d\n", m.expected_wkc());
  m.request(DriveRequest::Enable);
  long ok = 0, bad = 0, enabled_at = -1, fresh = 0, stalled = 0;
  int first_bad = -1;
  JointSample s, first{};
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  const long period_ns = static_cast<long>(cfg.cycle_time_s * 1e9);
  for (long k = 0; k < cycles; ++k) {
    const std::array<double, kNumDrives> tau{torque, torque, torque};
    s = m.cycle(tau);
    if (k == 0) first = s;
    if (s.ok) ++ok; else { ++bad; if (first_bad < 0) first_bad = static_cast<int>(k); }
    if (s.torque_enabled && enabled_at < 0) enabled_at = k;
    if (s.imu_fresh) ++fresh;
    if (s.imu_stalled) ++stalled;
    if (paced) {
      t.tv_nsec += period_ns;
      while (t.tv_nsec >= 1000000000L) { t.tv_nsec -= 1000000000L; ++t.tv_sec; }
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr);
    }
  }
  std::printf("cycles %ld\ncycles_ok %ld\ncycles_bad %ld\nfirst_bad %d\nlast_wkc %d\n", cycles, ok, bad, first_bad, s.wkc);
  std::printf("enabled_at %ld\n", enabled_at);
  for (int j = 0; j < kNumDrives; ++j)
    std::printf("joint %d state %s q0_rad %.9f q_rad %.9f tau_measured_Nm %.6f\n", j, to_string(s.state[j]),
                first.q_rad[j], s.q_rad[j], s.tau_measured_Nm[j]);
  std::printf("imu_counter %u\nimu_fresh %ld\nimu_stalled %ld\nimu_acc %.5f %.5f %.5f\n", s.imu.counter, fresh, stalled,
              s.imu.acc_mps2[0], s.imu.acc_mps2[1], s.imu.acc_mps2[2]);
  m.request(DriveRequest::QuickStop);
  for (int k = 0; k < 30; ++k) m.cycle({0, 0, 0});
  m.stop();
  return bad == 0 ? 0 : 1;
}
