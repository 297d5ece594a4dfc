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

using namespace reflex::ethercat;

int main(int argc, char** argv) {
  std::string config, interface;
  long cycles = 1000;
  double torque = 0.0;
  bool paced = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) { std::fprintf(stderr, "reflex-ethercat-check: %s needs a value\n", a.c_str()); std::exit(2); }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::printf("usage: reflex-ethercat-check --config FILE [--interface IF] [--cycles N] [--torque NM] [--unpaced]\n"
                  "Brings the EtherCAT bus up to OP (identities checked), enables the drives, runs N cycles at\n"
                  "the config's cycle time (--unpaced: back to back) with NM on every joint, prints the result.\n");
      return 0;
    }
    if (a == "--version") { std::printf("reflex-ethercat-check " REFLEX_VERSION " (git " REFLEX_GIT ")\n"); return 0; }
    if (a == "--config") config = next();
    else if (a == "--interface") interface = next();
    else if (a == "--cycles") cycles = std::stol(next());
    else if (a == "--torque") torque = std::stod(next());
    else if (a == "--unpaced") paced = false;
    else { std::fprintf(stderr, "reflex-ethercat-check: unknown argument '%s' (--help)\n", a.c_str()); return 2; }
  }
  HardwareConfig cfg;
  try {
    cfg = load_hardware(config);
  } catch (const reflex::config::ConfigError& e) {
    std::fprintf(stderr, "reflex-ethercat-check: %s\n", e.what());
    return 2;
  }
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
