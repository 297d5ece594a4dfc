// reflex-ethercat-emu: the bench's EtherCAT bus (three S300/S700 drives, the EasyCAT IMU) on the
// far end of a network interface (a veth pair in a private namespace), answering the master's
// frames through a raw AF_PACKET socket (EtherType 0x88A4). Faults are injected from the command
// line (--at CYCLE:COMMAND) or a control socket (--control PATH, one command per datagram):
//   link-down MS | drop N | fault POS | fault-hold POS | clear POS | stall | unstall | quit
// --scenario FILE puts the MuJoCo bench behind the bus (mujoco_plant.h): the scenario's robot,
// obstacle, profile and seed, and REFLEX_TRUTH on LCM (evaluation in simulation only).
#include <arpa/inet.h>
#include <linux/if_packet.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "plant.h"
#include "reflex/config/yaml_reader.h"
#ifdef REFLEX_EMU_MUJOCO
#include "mujoco_plant.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/service/runtime.h"
#endif
#include "reflex/ethercat/hardware_config.h"
#include "slaves.h"

using namespace reflex::ethercat;
using namespace reflex::ethercat::emu;

namespace {

void usage() {
  std::printf(
      "usage: reflex-ethercat-emu --config config/hardware/imes_bench.yaml --interface IF\n"
      "         [--control PATH] [--wrong-identity POS] [--at CYCLE:COMMAND]... [--verbose]\n"
      "Emulates the bench's EtherCAT slaves behind IF (raw socket, needs CAP_NET_RAW; run it in a\n"
      "private network namespace on one end of a veth pair). Commands (--at or the control socket):\n"
      "  link-down MS   interface down for MS milliseconds (the master loses the link)\n"
      "  drop N         answer none of the next N frames\n"
      "  fault POS      the drive at bus position POS faults (a fault reset clears it)\n"
      "  fault-hold POS the same, and it persists until 'clear POS'\n"
      "  stall | unstall  the IMU counter stops / runs again\n"
      "  quit\n"
      "Prints 'ready' on stdout once it listens.\n"
      "The simulated world (a build with MuJoCo):\n"
      "  --scenario FILE [--set KEY=VALUE]... [--robot FILE] [--keys FILE] [--lcm-url URL]\n"
      "      the MuJoCo bench of the scenario behind the bus (its robot, obstacle, profile, seed),\n"
      "      one world sample per process-data frame, starting with the first frame after all\n"
      "      drives are enabled; publishes REFLEX_TRUTH signed as the bridge (ground truth for the\n"
      "      analysis: simulation only) and ends duration_s + 2 s of sample time after sample 0.\n"
      "      --at CYCLE then counts world samples. Without --scenario: a first-order joint model.\n"
      "Every controlword change is logged to stderr with the world sample, e.g.\n"
      "  [emu] drive 2: controlword 0x0002 (quick stop) at sample 412 (frame 530, rx 531): operation enabled -> quick stop active\n");
}

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

bool set_link(const std::string& ifname, bool up) {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, ifname.c_str(), IFNAMSIZ - 1);
  bool ok = ioctl(fd, SIOCGIFFLAGS, &ifr) == 0;
  if (ok) {
    if (up) ifr.ifr_flags |= IFF_UP; else ifr.ifr_flags &= ~IFF_UP;
    ok = ioctl(fd, SIOCSIFFLAGS, &ifr) == 0;
  }
  close(fd);
  return ok;
}

struct Emulator {
  std::string ifname;
  Bus bus;
  std::unique_ptr<Plant> plant;
  PlantInput plant_in;
  // The world's sample (-1: not started, or no world): set by the MuJoCo plant.
  std::function<long long()> world_sample = [] { return -1LL; };
  std::uint64_t rx_frames = 0;  // EtherCAT frames received (dropped ones included)
  std::vector<EmuDrive*> drives_by_pos = std::vector<EmuDrive*>(8, nullptr);
  EmuImu* imu = nullptr;
  int drop = 0;
  bool quit = false;
  bool verbose = false;
  std::chrono::steady_clock::time_point link_up_at{};
  bool link_down = false;

  void command(const std::string& line) {
    std::istringstream is(line);
    std::string c;
    long arg = 0;
    is >> c >> arg;
    std::fprintf(stderr, "[emu] cycle %llu: %s (sample %lld, rx %llu)\n", static_cast<unsigned long long>(bus.pd_frames),
                 line.c_str(), world_sample(), static_cast<unsigned long long>(rx_frames));
    if (c == "link-down") {
      link_down = set_link(ifname, false);
      link_up_at = std::chrono::steady_clock::now() + std::chrono::milliseconds(arg);
    } else if (c == "drop") {
      drop = static_cast<int>(arg);
    } else if ((c == "fault" || c == "fault-hold" || c == "clear") && arg > 0 && arg < 8 && drives_by_pos[arg]) {
      if (c == "clear") drives_by_pos[arg]->clear_fault();
      else drives_by_pos[arg]->inject_fault(c == "fault-hold");
    } else if (c == "stall" && imu) {
      imu->set_stalled(true);
    } else if (c == "unstall" && imu) {
      imu->set_stalled(false);
    } else if (c == "quit") {
      quit = true;
    } else {
      std::fprintf(stderr, "[emu] unknown command '%s'\n", line.c_str());
    }
  }
};

}  // namespace

int main(int argc, char** argv) {
  std::string config_path, ifname, control;
  int wrong_identity = 0;
  std::multimap<unsigned long long, std::string> schedule;
  bool verbose = false;
  std::string scenario_path, robot_path, keys_path, lcm_url;
  std::vector<std::string> sets;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) { std::fprintf(stderr, "reflex-ethercat-emu: %s needs a value\n", a.c_str()); std::exit(2); }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") { usage(); return 0; }
    else if (a == "--version") { std::printf("reflex-ethercat-emu " REFLEX_VERSION " (git " REFLEX_GIT ")\n"); return 0; }
    else if (a == "--config") config_path = next();
    else if (a == "--interface") ifname = next();
    else if (a == "--control") control = next();
    else if (a == "--wrong-identity") wrong_identity = std::atoi(next().c_str());
    else if (a == "--verbose") verbose = true;
    else if (a == "--scenario") scenario_path = next();
    else if (a == "--set") sets.push_back(next());
    else if (a == "--robot") robot_path = next();
    else if (a == "--keys") keys_path = next();
    else if (a == "--lcm-url") lcm_url = next();
    else if (a == "--at") {
      const std::string v = next();
      const auto colon = v.find(':');
      if (colon == std::string::npos) { std::fprintf(stderr, "reflex-ethercat-emu: --at expects CYCLE:COMMAND, got '%s'\n", v.c_str()); return 2; }
      schedule.emplace(std::stoull(v.substr(0, colon)), v.substr(colon + 1));
    } else { std::fprintf(stderr, "reflex-ethercat-emu: unknown argument '%s' (--help)\n", a.c_str()); return 2; }
  }
  if (config_path.empty() || ifname.empty()) { usage(); return 2; }
  HardwareConfig cfg;
  try {
    cfg = load_hardware(config_path);
  } catch (const reflex::config::ConfigError& e) {
    std::fprintf(stderr, "reflex-ethercat-emu: %s\n", e.what());
    return 2;
  }

  Emulator emu;
  emu.ifname = ifname;
  emu.verbose = verbose;
  double world_end_s = 0.0;  // [s] of sample time: the world ends then (0: never)
#ifdef REFLEX_EMU_MUJOCO
  reflex::service::LcmPtr lcm;
  MujocoPlant* world = nullptr;
  if (!scenario_path.empty()) {
    try {
      // Relative paths as the bridge takes them (scenario files name robot files so).
      auto resolve = [](const std::string& p) { return reflex::service::resolve_path(p, REFLEX_SOURCE_DIR); };
      const auto sc = reflex::robot::load_scenario(resolve(scenario_path), sets);
      const std::string rp = !robot_path.empty() ? robot_path
                             : !sc.robot.empty() ? sc.robot
                                                 : "config/robots/imes_bench_sim.yaml";
      const auto robot = reflex::config::load_robot(resolve(rp));
      reflex::service::CommonFlags f;
      f.lcm_url = lcm_url;
      f.keys_path = keys_path;
      lcm = reflex::service::make_lcm(f, "reflex-ethercat-emu", reflex::service::Source::kBridge);
      auto p = std::make_unique<MujocoPlant>(sc, robot, cfg, lcm.get());
      world = p.get();
      world_end_s = sc.duration_s + 2.0;
      emu.plant = std::move(p);
    } catch (const reflex::config::ConfigError& e) {
      std::fprintf(stderr, "reflex-ethercat-emu: config error: %s\n", e.what());
      return 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "reflex-ethercat-emu: %s\n", e.what());
      return 2;
    }
    emu.world_sample = [world] { return static_cast<long long>(world->sample()); };
  }
#else
  if (!scenario_path.empty()) {
    std::fprintf(stderr, "reflex-ethercat-emu: --scenario needs a build with MuJoCo (the sim bridge)\n");
    return 2;
  }
#endif
  if (!emu.plant) emu.plant = std::make_unique<FirstOrderPlant>();
  const bool world_plant = !scenario_path.empty();
  // Slaves in bus order, as the config places them.
  const int n = cfg.slave_count();
  for (int pos = 1; pos <= n; ++pos) {
    const bool last = pos == n;
    if (cfg.imu.position == pos) {
      Identity id = cfg.imu.identity;
      if (wrong_identity == pos) id.product += 1;
      auto s = std::make_unique<EmuImu>(pos, last, id, emu.plant.get());
      emu.imu = s.get();
      emu.bus.slaves.push_back(std::move(s));
      continue;
    }
    for (const auto& d : cfg.drives) {
      if (d.position != pos) continue;
      Identity id = d.identity;
      if (wrong_identity == pos) id.product += 1;
      auto s = std::make_unique<EmuDrive>(pos, last, id, d.scaling, d.joint, emu.plant.get(), &emu.plant_in);
      s->on_controlword = [&emu](int p, std::uint16_t cw, DriveState from, DriveState to) {
        const char* what = (cw & 0x80) ? "fault reset"
                           : (cw & 0x06) == 0x02 ? "quick stop"
                           : (cw & 0x02) == 0 ? "disable voltage"
                           : (cw & 0x0F) == 0x0F ? "enable operation"
                           : (cw & 0x07) == 0x07 ? "switch on" : "shutdown";
        std::fprintf(stderr, "[emu] drive %d: controlword 0x%04x (%s) at sample %lld (frame %llu, rx %llu): %s -> %s\n", p,
                     cw, what, emu.world_sample(), static_cast<unsigned long long>(emu.bus.pd_frames),
                     static_cast<unsigned long long>(emu.rx_frames), to_string(from), to_string(to));
      };
      emu.drives_by_pos[pos] = s.get();
      emu.bus.slaves.push_back(std::move(s));
    }
  }

  const int sock = socket(AF_PACKET, SOCK_RAW, htons(0x88A4));
  if (sock < 0) { std::perror("reflex-ethercat-emu: raw socket (needs CAP_NET_RAW)"); return 3; }
  const unsigned ifindex = if_nametoindex(ifname.c_str());
  if (ifindex == 0) { std::fprintf(stderr, "reflex-ethercat-emu: no interface '%s'\n", ifname.c_str()); return 3; }
  sockaddr_ll sll{};
  sll.sll_family = AF_PACKET;
  sll.sll_ifindex = static_cast<int>(ifindex);
  sll.sll_protocol = htons(0x88A4);
  if (bind(sock, reinterpret_cast<sockaddr*>(&sll), sizeof sll) != 0) { std::perror("reflex-ethercat-emu: bind"); return 3; }
  int ctl = -1;
  if (!control.empty()) {
    ctl = socket(AF_UNIX, SOCK_DGRAM, 0);
    sockaddr_un un{};
    un.sun_family = AF_UNIX;
    std::strncpy(un.sun_path, control.c_str(), sizeof un.sun_path - 1);
    unlink(control.c_str());
    if (bind(ctl, reinterpret_cast<sockaddr*>(&un), sizeof un) != 0) { std::perror("reflex-ethercat-emu: control socket"); return 3; }
  }
  std::printf("ready\n");
  std::fflush(stdout);

  // The MuJoCo world steps inside the frame, before it is answered; schedule by world sample.
  std::int64_t last_scheduled = -1;
  auto run_schedule = [&](unsigned long long at) {
    auto range = schedule.equal_range(at);
    for (auto it = range.first; it != range.second; ++it) emu.command(it->second);
  };
  if (world_plant) {
    emu.bus.between = [&] {
      emu.plant->step(cfg.cycle_time_s, emu.plant_in);
      const long long ks = emu.world_sample();
      if (ks >= 0 && ks != last_scheduled) {
        last_scheduled = ks;
        run_schedule(static_cast<unsigned long long>(ks));
        if (world_end_s > 0 && ks * cfg.cycle_time_s > world_end_s) {
          std::fprintf(stderr, "[emu] world: sample %lld, past duration_s + 2 s; quitting\n", ks);
          emu.quit = true;
        }
      }
    };
  }
  // SIGINT / SIGTERM (the launcher's stop): leave the loop and exit 0.
  struct sigaction sa{};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::vector<std::uint8_t> buf(2048);
  while (!emu.quit && !g_stop) {
    if (emu.link_down && std::chrono::steady_clock::now() >= emu.link_up_at) {
      set_link(ifname, true);
      emu.link_down = false;
      std::fprintf(stderr, "[emu] link up\n");
    }
    pollfd fds[2] = {{sock, POLLIN, 0}, {ctl, POLLIN, 0}};
    if (poll(fds, ctl >= 0 ? 2 : 1, 20) <= 0) continue;
    if (ctl >= 0 && (fds[1].revents & POLLIN)) {
      char line[256];
      const ssize_t k = recv(ctl, line, sizeof line - 1, 0);
      if (k > 0) { line[k] = 0; emu.command(line); }
    }
    if (!(fds[0].revents & POLLIN)) continue;
    const ssize_t k = recv(sock, buf.data(), buf.size(), 0);
    if (k <= 0) continue;
    ++emu.rx_frames;
    if (emu.drop > 0) {
      --emu.drop;
      std::fprintf(stderr, "[emu] dropped frame (rx %llu, sample %lld)\n", static_cast<unsigned long long>(emu.rx_frames),
                   emu.world_sample());
      continue;
    }
    const std::uint64_t before = emu.bus.pd_frames;
    if (!emu.bus.process(buf.data(), static_cast<int>(k), cfg.cycle_time_s)) continue;
    if (send(sock, buf.data(), static_cast<size_t>(k), 0) < 0 && verbose) std::perror("[emu] send");
    if (emu.bus.pd_frames != before && !world_plant) {
      emu.plant->step(cfg.cycle_time_s, emu.plant_in);
      run_schedule(emu.bus.pd_frames);
    }
  }
  close(sock);
  if (ctl >= 0) { close(ctl); unlink(control.c_str()); }
  return 0;
}
