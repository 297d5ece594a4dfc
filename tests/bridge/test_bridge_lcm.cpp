// reflex-bridge as a process over udpm (this executable runs inside tools/netns-run): the test is
// its echo peer (answers every joints sample with RUN unless a case says otherwise) and checks
// what the bridge publishes: scenario contacts, determinism, watchdog, reactions, bad input,
// sensor statistics, IMU delay, realtime mode.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <set>

#include "echo_peer.h"
#include "reflex/core/imu_model.h"
#include "reflex/core/robot_config.h"

using reflex::bridge_test::EchoPeer;
using reflex::bridge_test::RunResult;
using reflex::safety_cmd_t;

namespace {

std::string scen(const std::string& n) {
  return std::string(REFLEX_SOURCE_DIR) + "/config/scenarios/" + n + ".yaml";
}

std::vector<std::string> args(const std::string& name, std::vector<std::string> sets = {},
                              std::vector<std::string> extra = {}) {
  std::vector<std::string> a{REFLEX_BRIDGE_EXE, "--scenario", scen(name)};
  for (auto& s : sets) {
    a.push_back("--set");
    a.push_back(s);
  }
  for (auto& e : extra) a.push_back(e);
  return a;
}

void require_netns() {
  const char* in = std::getenv("REFLEX_IN_NETNS");
  REQUIRE(in != nullptr);  // never send udpm in the machine's own namespace
}

double speed(const reflex::truth_t& t) { return std::hypot(t.xd_E[0], t.xd_E[1]); }

std::string last_detail(const RunResult& r) { return r.status.empty() ? "" : r.status.back().detail; }

std::int64_t counter(const RunResult& r, const std::string& name) {
  if (r.status.empty()) return -1;
  const auto& s = r.status.back();
  for (int i = 0; i < s.n_counters; ++i)
    if (s.counter_names[i] == name) return s.counter_values[i];
  return -1;
}

// Decoded measurement content without the publish stamp (M: imu_t or joints_t).
template <class M>
std::string strip_stamp(const std::string& raw) {
  M m{};
  m.decode(raw.data(), 0, static_cast<int>(raw.size()));
  m.publish_mono_us = 0;
  std::string out(m.getEncodedSize(), '\0');
  m.encode(&out[0], 0, static_cast<int>(out.size()));
  return out;
}
const auto strip_imu = strip_stamp<reflex::imu_t>;
const auto strip_joints = strip_stamp<reflex::joints_t>;

}  // namespace

TEST_CASE("Each contact scenario touches the intended body and no other", "[bridge][lcm][scenario]") {
  require_netns();
  struct Case {
    const char* name;
    std::set<std::string> bodies;
  };
  const std::vector<Case> cases = {
      {"contact_free_rectangle", {}},
      {"platform_collision", {"platform"}},
      {"link1_collision", {"chain1_link1"}},
      {"link2_collision", {"chain3_link2"}},
      {"chain_clamping", {"chain2_link1", "chain2_link2"}},
  };
  for (const auto& c : cases) {
    INFO(c.name);
    EchoPeer peer;
    peer.record = false;
    const RunResult r = peer.run(args(c.name));
    INFO(r.stderr_text);
    REQUIRE(r.exit_code == 0);
    std::set<std::string> seen;
    double fmax = 0, loop = 0, vmax = 0;
    std::int64_t first = -1;
    for (const auto& t : r.truth) {
      for (const auto& b : t.bodies) seen.insert(b);
      fmax = std::max(fmax, t.contact_force_n);
      loop = std::max(loop, t.loop_closure_err_m);
      vmax = std::max(vmax, speed(t));
      if (first < 0 && t.contact_force_n > 0) first = t.seq;
      // Contact wrench only while in contact.
      if (t.n_bodies == 0) REQUIRE(std::abs(t.wrench_ext_x[0]) + std::abs(t.wrench_ext_x[2]) == 0.0);
    }
    std::printf("[lcm scenario %s] %zu samples, bodies {", c.name, r.truth.size());
    for (const auto& b : seen) std::printf(" %s", b.c_str());
    std::printf(" }, first contact seq %lld, max force %.1f N, max speed %.3f m/s, loop %.4f mm, "
                "wall %.2f s\n", static_cast<long long>(first), fmax, vmax, loop * 1e3, r.wall_s);
    CHECK(seen == c.bodies);
    CHECK(r.truth.size() >= 1000);
    CHECK(loop < 1e-4);
    if (!c.bodies.empty()) CHECK(fmax > 10.0);
    CHECK(counter(r, "missing_answers") == 0);
  }
}

TEST_CASE("Two runs with the same seed publish identical measurements", "[bridge][lcm][determinism]") {
  require_netns();
  auto once = [](const std::string& seed) {
    EchoPeer peer;
    return peer.run(args("platform_collision", {"seed=" + seed, "duration_s=0.8",
                                                "sim.imu.delay_ms=2"}));
  };
  const RunResult a = once("5"), b = once("5"), c = once("6");
  REQUIRE(a.exit_code == 0);
  REQUIRE(b.exit_code == 0);
  REQUIRE(a.joints_raw.size() == 800);
  REQUIRE(a.imu_raw.size() == 798);
  REQUIRE(a.joints_raw.size() == b.joints_raw.size());
  REQUIRE(a.imu_raw.size() == b.imu_raw.size());
  for (size_t i = 0; i < a.joints_raw.size(); ++i)
    REQUIRE(strip_joints(a.joints_raw[i]) == strip_joints(b.joints_raw[i]));
  for (size_t i = 0; i < a.imu_raw.size(); ++i) REQUIRE(strip_imu(a.imu_raw[i]) == strip_imu(b.imu_raw[i]));
  // The comparison saw real content (the decoders work: gravity on the accelerometer).
  reflex::imu_t m0{};
  REQUIRE(m0.decode(a.imu_raw[0].data(), 0, static_cast<int>(a.imu_raw[0].size())) >= 0);
  CHECK(std::abs(m0.f_S_mps2[2]) > 9.0);
  bool differ = false;
  for (size_t i = 0; i < std::min(a.imu_raw.size(), c.imu_raw.size()); ++i)
    differ = differ || strip_imu(a.imu_raw[i]) != strip_imu(c.imu_raw[i]);
  CHECK(differ);
}

TEST_CASE("Watchdog: without safety commands the robot brakes to rest and says why",
          "[bridge][lcm][watchdog]") {
  require_netns();
  EchoPeer peer;
  const std::int64_t k_last = 560;  // the rectangle's first side, near full speed
  peer.hook = [&](std::int64_t k, safety_cmd_t&) { return k <= k_last; };
  const double a_max = 20.0;
  const RunResult r = peer.run(
      args("contact_free_rectangle", {"lockstep.total_timeout_s=1.0", "lockstep.first_wait_ms=200"}));
  // The run ends with an error naming what was awaited.
  CHECK(r.exit_code == 1);
  CHECK(r.stderr_text.find("REFLEX_SAFETY") != std::string::npos);
  CHECK(r.stderr_text.find("answers_seq=") != std::string::npos);
  bool said_watchdog = false;
  for (const auto& s : r.status) said_watchdog = said_watchdog || s.detail.find("watchdog") != std::string::npos;
  CHECK(said_watchdog);
  CHECK(counter(r, "watchdog_stops") == 1);
  // Sample time: the last answer was for k_last; the trip happens 10 ms later.
  double v_trip = 0, decel_max = 0;
  std::int64_t k_rest = -1;
  const std::int64_t k_trip = k_last + 11;
  for (const auto& t : r.truth) {
    if (t.seq == k_trip) v_trip = speed(t);
    if (t.seq > k_trip) {
      decel_max = std::max(decel_max, std::hypot(t.xdd_E[0], t.xdd_E[1]));
      if (k_rest < 0 && speed(t) < 1e-3) k_rest = t.seq;
    }
  }
  const double t_stop_ms = static_cast<double>(k_rest - k_trip);
  std::printf("[watchdog] trip at %.3f m/s, at rest (< 1 mm/s) after %.0f ms (ideal %.0f ms), "
              "peak deceleration %.2f m/s^2 (limit %.0f)\n", v_trip, t_stop_ms, 1e3 * v_trip / a_max,
              decel_max, a_max);
  REQUIRE(v_trip > 0.5);
  REQUIRE(k_rest > 0);
  CHECK(t_stop_ms <= 1e3 * v_trip / a_max + 15.0);
  CHECK(decel_max <= 1.1 * a_max);
  CHECK(speed(r.truth.back()) < 1e-4);
}

TEST_CASE("STOP brakes and holds and RETRACT moves back by the given distance", "[bridge][lcm][reaction]") {
  require_netns();
  for (int mode : {static_cast<int>(safety_cmd_t::STOP), static_cast<int>(safety_cmd_t::RETRACT)}) {
    EchoPeer peer;
    peer.hook = [&](std::int64_t k, safety_cmd_t& c) {
      if (k >= 560) {
        c.mode = static_cast<std::int8_t>(mode);
        c.reason = "test";
        c.direction[0] = -1.0;
        c.distance[0] = 0.05;
      }
      return true;
    };
    const RunResult r = peer.run(args("contact_free_rectangle", {"duration_s=1.2"}));
    REQUIRE(r.exit_code == 0);
    // Braking end: first sample at rest after the command.
    double x_rest = 0;
    std::int64_t k_rest = -1;
    for (const auto& t : r.truth)
      if (t.seq > 565 && k_rest < 0 && speed(t) < 1e-3) {
        k_rest = t.seq;
        x_rest = t.x_E[0];
      }
    REQUIRE(k_rest > 0);
    const auto& end = r.truth.back();
    CHECK(speed(end) < 1e-4);
    if (mode == safety_cmd_t::STOP) {
      CHECK(end.x_E[0] == Approx(x_rest).margin(1e-3));
      CHECK(last_detail(r).find("STOP by safety") != std::string::npos);
    } else {
      CHECK(end.x_E[0] == Approx(x_rest - 0.05).margin(1.5e-3));
      CHECK(last_detail(r).find("RETRACT by safety") != std::string::npos);
    }
  }
}

TEST_CASE("HOLD brakes and holds, and RUN after a stop resumes via the trajectory start",
          "[bridge][lcm][reaction]") {
  require_netns();
  SECTION("hold") {
    EchoPeer peer;
    peer.hook = [](std::int64_t k, safety_cmd_t& c) {
      if (k >= 560) c.mode = safety_cmd_t::HOLD;
      return true;
    };
    const RunResult r = peer.run(args("contact_free_rectangle", {"duration_s=1.0"}));
    REQUIRE(r.exit_code == 0);
    CHECK(speed(r.truth.back()) < 1e-4);
    CHECK(last_detail(r).find("HOLD by safety") != std::string::npos);
  }
  SECTION("resume") {
    EchoPeer peer;
    peer.hook = [](std::int64_t k, safety_cmd_t& c) {
      if (k >= 560 && k < 700) c.mode = safety_cmd_t::STOP;
      return true;
    };
    const RunResult r = peer.run(args("contact_free_rectangle", {"duration_s=3.5"}));
    REQUIRE(r.exit_code == 0);
    const double x0 = -0.2, y0 = -0.2;  // the rectangle's first corner
    std::int64_t k_home = -1;
    double v_after = 0;
    for (const auto& t : r.truth) {
      if (t.seq > 700 && k_home < 0 && std::hypot(t.x_E[0] - x0, t.x_E[1] - y0) < 1e-3 &&
          speed(t) < 1e-3)
        k_home = t.seq;
      if (k_home > 0 && t.seq > k_home) v_after = std::max(v_after, speed(t));
    }
    std::printf("[resume] back at the trajectory start at sample %lld, then up to %.2f m/s\n",
                static_cast<long long>(k_home), v_after);
    CHECK(k_home > 700);
    CHECK(v_after > 1.0);
    bool resumed = false;
    for (const auto& st : r.status) resumed = resumed || st.detail.find("resumed on RUN") != std::string::npos;
    CHECK(resumed);
  }
}

TEST_CASE("Bad input: malformed messages counted and NaN command stops and config errors exit != 0",
          "[bridge][lcm][badinput]") {
  require_netns();
  SECTION("malformed and NaN") {
    EchoPeer peer;
    peer.after = [](std::int64_t k, lcm::LCM& l) {
      if (k == 100 || k == 101) {
        // Unsigned junk is dropped by authentication; signed junk (a key holder's bug) reaches
        // the decoder, which counts it.
        std::uint8_t junk[128] = "not a safety command";
        const std::size_t n = sizeof "not a safety command";
        l.publish("REFLEX_SAFETY", junk, n);
        const std::size_t m = reflex::service::authenticator(l)->sign("REFLEX_SAFETY", junk, n);
        l.publish("REFLEX_SAFETY", junk, static_cast<unsigned>(m));
      }
    };
    peer.hook = [](std::int64_t k, safety_cmd_t& c) {
      if (k == 560) {
        c.mode = safety_cmd_t::RETRACT;
        c.direction[0] = std::nan("");
        c.distance[0] = 0.05;
      }
      return true;
    };
    const RunResult r = peer.run(args("contact_free_rectangle", {"duration_s=0.7"}));
    REQUIRE(r.exit_code == 0);
    CHECK(counter(r, "malformed_msgs") == 2);
    CHECK(counter(r, "auth_unauthenticated") == 2);
    CHECK(counter(r, "rejected_cmds") == 1);
    bool reported = false;
    for (const auto& s : r.status)
      reported = reported || (s.state == reflex::status_t::FAULT &&
                              s.detail.find("non-finite") != std::string::npos);
    CHECK(reported);
    // It stopped (and holds: a completed stop resumes only on RUN, which follows and moves it
    // back to the trajectory start slowly, so the speed stays low).
    double vmin = 1e9;
    for (const auto& t : r.truth)
      if (t.seq > 561 && t.seq < 700) vmin = std::min(vmin, speed(t));
    CHECK(vmin < 1e-3);
  }
  SECTION("config errors name file and key") {
    EchoPeer peer;
    RunResult r = peer.run(args("contact_free_rectangle", {"trajectory.max_speedd_mps=1"}));
    CHECK(r.exit_code == 2);
    CHECK(r.stderr_text.find("contact_free_rectangle.yaml") != std::string::npos);
    CHECK(r.stderr_text.find("trajectory.max_speedd_mps") != std::string::npos);
    r = peer.run(args("contact_free_rectangle", {"sim.imu.delay_ms=500"}));
    CHECK(r.exit_code == 2);
    CHECK(r.stderr_text.find("sim.imu.delay_ms") != std::string::npos);
    r = peer.run(args("contact_free_rectangle", {"trajectory.size_m=[0.7, 0.7]"}));
    CHECK(r.exit_code == 2);
    CHECK(r.stderr_text.find("leaves the task space") != std::string::npos);
    r = peer.run(args("contact_free_rectangle", {"lockstep.total_timeout_s=0.5"}));
    CHECK(r.exit_code == 2);
    CHECK(r.stderr_text.find("lockstep.first_wait_ms") != std::string::npos);
    CHECK(r.stderr_text.find("less than total_timeout_s") != std::string::npos);
    r = peer.run({REFLEX_BRIDGE_EXE, "--scenario", "/nonexistent/scenario.yaml"});
    CHECK(r.exit_code == 2);
    CHECK(r.stderr_text.find("/nonexistent/scenario.yaml") != std::string::npos);
  }
}

TEST_CASE("Sensors through the bridge at rest: noise and bias within spec over 10 s",
          "[bridge][lcm][sensors]") {
  require_netns();
  EchoPeer peer;
  const RunResult r = peer.run(args("contact_free_rectangle",
                                    {"trajectory.type=hold", "duration_s=10", "seed=3"}));
  REQUIRE(r.exit_code == 0);
  REQUIRE(r.joints_raw.size() == 10000);
  REQUIRE(r.truth.size() == 10000);
  REQUIRE(r.imu_raw.size() == 10000);
  // Encoders: q_meas - q_true.
  double s1[3] = {0, 0, 0}, s2[3] = {0, 0, 0};
  for (size_t i = 0; i < r.joints_raw.size(); ++i) {
    reflex::joints_t j{};
    j.decode(r.joints_raw[i].data(), 0, static_cast<int>(r.joints_raw[i].size()));
    REQUIRE(j.seq == r.truth[i].seq);
    for (int a = 0; a < 3; ++a) {
      const double e = j.q_a_rad[a] - r.truth[i].q_a_rad[a];
      s1[a] += e;
      s2[a] += e * e;
    }
  }
  const double sig_enc = 4e-4 * reflex::core::kDegToRad;
  for (int a = 0; a < 3; ++a) {
    const double m = s1[a] / 1e4, sd = std::sqrt(s2[a] / 1e4 - m * m);
    std::printf("[sensors] encoder %d: mean %.2e deg, std %.3e deg (spec 4e-4)\n", a,
                m / reflex::core::kDegToRad, sd / reflex::core::kDegToRad);
    CHECK(std::abs(m) < 4 * sig_enc / 100);
    CHECK(sd == Approx(sig_enc).epsilon(0.05));
  }
  // IMU at rest: f_true = S_R_E [0, 0, 9.81] (gravity only), omega_true = 0.
  const Eigen::Vector3d eul = Eigen::Vector3d(2.8, -5.2, 2.3) * reflex::core::kDegToRad;
  Eigen::Vector3d w_true, f_true;
  const Eigen::Vector3d x = Eigen::Vector3d(r.truth[0].x_E[0], r.truth[0].x_E[1], r.truth[0].x_E[2]);
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  reflex::core::imu_output<double>(x, zero, zero,
                                   Eigen::Vector3d(-0.005, 0.001, -0.097), eul,
                                   Eigen::Vector3d(0, 0, -9.81), w_true, f_true);
  double fa[3] = {0, 0, 0}, fa2[3] = {0, 0, 0}, wa[3] = {0, 0, 0}, wa2[3] = {0, 0, 0};
  for (const auto& raw : r.imu_raw) {
    reflex::imu_t m{};
    REQUIRE(m.decode(raw.data(), 0, static_cast<int>(raw.size())) >= 0);
    for (int a = 0; a < 3; ++a) {
      const double ef = m.f_S_mps2[a] - f_true[a], ew = m.omega_S_radps[a] - w_true[a];
      fa[a] += ef;
      fa2[a] += ef * ef;
      wa[a] += ew;
      wa2[a] += ew * ew;
    }
  }
  const double sa = 180e-6 * 9.80665 * std::sqrt(500.0), sg = 0.007 * reflex::core::kDegToRad * std::sqrt(500.0);
  for (int a = 0; a < 3; ++a) {
    const double mf = fa[a] / 1e4, sf = std::sqrt(fa2[a] / 1e4 - mf * mf);
    const double mw = wa[a] / 1e4, sw = std::sqrt(wa2[a] / 1e4 - mw * mw);
    std::printf("[sensors] accel %d: bias %.4f m/s^2 (|.| <= %.4f), std %.4f (spec %.4f); gyro %d: "
                "bias %.4f deg/s (|.| <= 3), std %.4f deg/s (spec %.4f)\n", a, mf, 0.04 * 9.80665,
                sf, sa, a, mw / reflex::core::kDegToRad, sw / reflex::core::kDegToRad,
                sg / reflex::core::kDegToRad);
    CHECK(std::abs(mf) <= 0.04 * 9.80665 + 4 * sa / 100);
    CHECK(std::abs(mw) <= 3 * reflex::core::kDegToRad + 4 * sg / 100);
    CHECK(sf == Approx(sa).epsilon(0.05));
    CHECK(sw == Approx(sg).epsilon(0.05));
  }
}

TEST_CASE("IMU transport delay: the IMU published at sample k measured sample k - d",
          "[bridge][lcm][imu]") {
  require_netns();
  EchoPeer peer;
  const RunResult r = peer.run(args("contact_free_rectangle", {"sim.imu.delay_ms=3", "duration_s=0.2"}));
  REQUIRE(r.exit_code == 0);
  REQUIRE(r.imu_raw.size() == 197);
  for (size_t i = 0; i < r.imu_raw.size(); ++i) {
    reflex::imu_t m{};
    m.decode(r.imu_raw[i].data(), 0, static_cast<int>(r.imu_raw[i].size()));
    CHECK(m.seq == static_cast<std::int64_t>(i));
    CHECK(m.utime == m.seq * 1000);
  }
}

// Fault drill: the bridge measures every IMU sample but publishes none measured inside a burst.
std::vector<std::int64_t> imu_seqs(const RunResult& r) {
  std::vector<std::int64_t> out;
  for (const auto& raw : r.imu_raw) {
    reflex::imu_t m{};
    m.decode(raw.data(), 0, static_cast<int>(raw.size()));
    out.push_back(m.seq);
  }
  return out;
}

TEST_CASE("IMU burst drop removes exactly the IMU samples of each burst, nothing else",
          "[bridge][lcm][imu][fault]") {
  require_netns();
  SECTION("one burst as the tools send it (scalars)") {
    EchoPeer peer;
    const RunResult r = peer.run(args("contact_free_rectangle",
        {"duration_s=0.2", "sim.faults.imu_drop_start_s=0.05", "sim.faults.imu_drop_ms=5"}));
    REQUIRE(r.exit_code == 0);
    std::vector<std::int64_t> want;
    for (std::int64_t k = 0; k < 200; ++k)
      if (k < 50 || k >= 55) want.push_back(k);
    CHECK(imu_seqs(r) == want);
    CHECK(r.joints_raw.size() == 200);
    CHECK(r.truth.size() == 200);  // the simulation goes on
    CHECK(counter(r, "imu_dropped") == 5);
  }
  SECTION("several bursts, with a transport delay (bursts are in measurement time)") {
    EchoPeer peer;
    const RunResult r = peer.run(args("contact_free_rectangle",
        {"duration_s=0.2", "sim.imu.delay_ms=3", "sim.faults.imu_drop_start_s=[0.02, 0.1]",
         "sim.faults.imu_drop_ms=[1, 12]"}));
    REQUIRE(r.exit_code == 0);
    std::vector<std::int64_t> want;
    for (std::int64_t k = 0; k < 197; ++k)
      if (k != 20 && (k < 100 || k >= 112)) want.push_back(k);
    CHECK(imu_seqs(r) == want);
    CHECK(r.joints_raw.size() == 200);
    CHECK(counter(r, "imu_dropped") == 13);
  }
  SECTION("the same measurements outside the bursts as without the fault") {
    RunResult ra;
    {
      EchoPeer a;  // one peer at a time: a second one would queue this run's messages too
      ra = a.run(args("contact_free_rectangle", {"duration_s=0.1"}));
    }
    EchoPeer b;
    const RunResult rb = b.run(args("contact_free_rectangle",
        {"duration_s=0.1", "sim.faults.imu_drop_start_s=0.03", "sim.faults.imu_drop_ms=10"}));
    REQUIRE(ra.imu_raw.size() == 100);
    REQUIRE(rb.imu_raw.size() == 90);
    for (std::size_t i = 0, j = 0; i < ra.imu_raw.size(); ++i) {
      if (i >= 30 && i < 40) continue;
      CHECK(strip_imu(ra.imu_raw[i]) == strip_imu(rb.imu_raw[j++]));
    }
    REQUIRE(ra.joints_raw.size() == rb.joints_raw.size());
    for (std::size_t i = 0; i < ra.joints_raw.size(); ++i)
      CHECK(strip_joints(ra.joints_raw[i]) == strip_joints(rb.joints_raw[i]));
  }
  SECTION("mismatched burst lists are a config error naming the key") {
    EchoPeer peer;
    const RunResult r = peer.run(args("contact_free_rectangle",
        {"sim.faults.imu_drop_start_s=[0.1, 0.2, 0.3]", "sim.faults.imu_drop_ms=[5, 5]"}));
    CHECK(r.exit_code != 0);
    CHECK(r.stderr_text.find("sim.faults.imu_drop_ms") != std::string::npos);
    CHECK(r.imu_raw.empty());
  }
}

TEST_CASE("Realtime mode runs at 1 kHz on the monotonic clock and reports overruns",
          "[bridge][lcm][realtime]") {
  require_netns();
  EchoPeer peer;
  peer.record = false;
  const RunResult r = peer.run(args("contact_free_rectangle", {"duration_s=0.5"}, {"--mode", "realtime"}));
  REQUIRE(r.exit_code == 0);
  CHECK(r.truth.size() == 500);
  CHECK(r.wall_s >= 0.49);
  REQUIRE(!r.status.empty());
  std::printf("[realtime] 500 samples in %.3f s wall, %lld overruns, max cycle %.0f us\n", r.wall_s,
              static_cast<long long>(r.status.back().overruns), r.status.back().cycle_time_us_max);
  CHECK(r.status.back().overruns >= 0);
}

// Issue 19, finding 2: in realtime the bridge applied every valid-looking command, so a rogue RUN
// resumed a latched HOLD and, with the safety dead, fed the watchdog and pressed on.
TEST_CASE("A rogue's RUN neither resumes a held robot nor feeds the watchdog", "[bridge][lcm][auth]") {
  require_netns();
  // The rogue knows the protocol and the sample numbers but not the keys: its own key, signing as
  // the safety, and plain unsigned messages.
  const std::string rogue_keys = "/tmp/reflex_rogue_keys_" + std::to_string(getpid());
  {
    std::ofstream f(rogue_keys);
    f << "safety " << std::string(64, '7') << "\n";
  }
  chmod(rogue_keys.c_str(), 0600);
  lcm::LCM rogue("");
  reflex::service::attach_authenticator(
      rogue, std::make_unique<reflex::service::Authenticator>(reflex::service::load_key_file(rogue_keys),
                                                              reflex::service::Source::kSafety));
  std::vector<std::uint8_t> buf(1024);
  auto rogue_run = [&](std::int64_t k, lcm::LCM&) {
    if (k < 300) return;
    safety_cmd_t c{};
    c.utime = k * 1000;
    c.answers_seq = k;
    c.seq = k;
    c.mode = safety_cmd_t::RUN;
    reflex::service::publish_encoded(rogue, "REFLEX_SAFETY", c, buf);  // signed, wrong key
    rogue.publish("REFLEX_SAFETY", &c);                                // unsigned
  };
  auto at_rest_after = [](const RunResult& r, std::int64_t k0) {
    double vmax = 0;
    for (const auto& t : r.truth)
      if (t.seq > k0) vmax = std::max(vmax, speed(t));
    return vmax;
  };
  SECTION("held by the safety") {
    EchoPeer peer;
    peer.hook = [](std::int64_t k, safety_cmd_t& c) {
      if (k >= 300) {
        c.mode = safety_cmd_t::HOLD;
        c.latched = true;
      }
      return true;
    };
    peer.after = rogue_run;
    const RunResult r = peer.run(args("contact_free_rectangle", {"duration_s=0.8"}, {"--mode", "realtime"}));
    REQUIRE(r.exit_code == 0);
    std::printf("[rogue, held] max speed after 0.45 s %.2e m/s; bridge dropped %lld bad-MAC, %lld unsigned\n",
                at_rest_after(r, 450), static_cast<long long>(counter(r, "auth_bad_mac")),
                static_cast<long long>(counter(r, "auth_unauthenticated")));
    CHECK(at_rest_after(r, 450) < 1e-3);
    CHECK(counter(r, "auth_bad_mac") >= 400);
    CHECK(counter(r, "auth_unauthenticated") >= 400);
  }
  SECTION("safety dead") {
    EchoPeer peer;
    peer.hook = [](std::int64_t k, safety_cmd_t&) { return k < 300; };
    peer.after = rogue_run;
    const RunResult r = peer.run(args("contact_free_rectangle", {"duration_s=0.8"}, {"--mode", "realtime"}));
    CHECK(counter(r, "watchdog_stops") == 1);
    CHECK(at_rest_after(r, 450) < 1e-3);
  }
  unlink(rogue_keys.c_str());
}

TEST_CASE("A latched STOP is obeyed whatever sample it answers; other late answers are not",
          "[bridge][lcm][reaction]") {
  require_netns();
  // The safety's own deadline answers the oldest unanswered sample (or, on a silent joints stream,
  // the next one): the bridge must not hold that STOP back until its turn.
  for (const char* mode : {"lockstep", "realtime"}) {
    for (bool latched : {true, false}) {
      EchoPeer peer;
      std::vector<std::uint8_t> buf(1024);
      peer.hook = [&](std::int64_t k, safety_cmd_t& c) {
        if (latched && k > 560) {  // as the safety goes on after its latch
          c.mode = safety_cmd_t::STOP;
          c.latched = true;
          c.reason = "deadline";
        }
        return true;
      };
      peer.after = [&](std::int64_t k, lcm::LCM& lcm) {
        if (k != 560) return;
        safety_cmd_t c{};
        c.utime = (k - 6) * 1000;
        c.answers_seq = k - 6;  // answered long ago with RUN
        c.seq = 1000000;
        c.mode = safety_cmd_t::STOP;
        c.latched = latched;
        c.reason = "deadline";
        reflex::service::publish_encoded(lcm, "REFLEX_SAFETY", c, buf);
      };
      const RunResult r = peer.run(args("contact_free_rectangle", {"duration_s=1.0"}, {"--mode", mode}));
      REQUIRE(r.exit_code == 0);
      bool stopped = false;
      for (const auto& st : r.status)
        stopped = stopped || st.detail.find("STOP by safety (answers seq 554): deadline") != std::string::npos;
      INFO(mode << (latched ? " latched" : " not latched") << ": " << last_detail(r));
      if (latched) {
        CHECK(stopped);
        CHECK(counter(r, "latched_stops_out_of_turn") == 1);
        CHECK(speed(r.truth.back()) < 1e-4);
      } else {
        CHECK(!stopped);
        CHECK(counter(r, "latched_stops_out_of_turn") == 0);
        CHECK(speed(r.truth.back()) > 0.05);  // still running the rectangle
      }
    }
  }
}

TEST_CASE("The bridge's --backend: sim by default, ethercat in lockstep refused, "
          "sample_period_s reaches every stamp", "[bridge][lcm][backend]") {
  require_netns();
  auto once = [](std::vector<std::string> a) {
    EchoPeer peer;  // one peer per run, as the determinism test
    return peer.run(a);
  };
  const RunResult a = once(args("platform_collision", {"duration_s=0.3"}));
  const RunResult b = once(args("platform_collision", {"duration_s=0.3"}, {"--backend", "sim"}));
  REQUIRE(a.exit_code == 0);
  REQUIRE(b.exit_code == 0);
  REQUIRE(a.joints_raw.size() == 300);
  REQUIRE(b.joints_raw.size() == 300);
  for (std::size_t i = 0; i < a.joints_raw.size(); ++i)
    REQUIRE(strip_joints(a.joints_raw[i]) == strip_joints(b.joints_raw[i]));

  RunResult e = once(args("platform_collision", {}, {"--backend", "ethercat"}));
  CHECK(e.exit_code == 2);
  // Built with the SOEM master: lockstep (the default mode) is refused on hardware; without it,
  // the missing master is named.
  CHECK((e.stderr_text.find("--mode lockstep refused: a real robot cannot wait") != std::string::npos ||
         e.stderr_text.find("built without the EtherCAT master") != std::string::npos));
  e = once(args("platform_collision", {}, {"--backend", "mujoco"}));
  CHECK(e.exit_code == 2);
  CHECK(e.stderr_text.find("expected sim or ethercat, got 'mujoco'") != std::string::npos);

  // One period, configured once (issue 17): 2 ms samples stamp utime = 2000 seq on every channel.
  const RunResult t = once(args("platform_collision", {"duration_s=0.3", "sample_period_s=0.002", "sim.substeps=8"}));
  REQUIRE(t.exit_code == 0);
  REQUIRE(t.joints_raw.size() == 150);
  REQUIRE(t.truth.size() == 150);
  REQUIRE(t.imu_raw.size() == 150);
  for (std::size_t i = 0; i < t.joints_raw.size(); ++i) {
    reflex::joints_t j{};
    REQUIRE(j.decode(t.joints_raw[i].data(), 0, static_cast<int>(t.joints_raw[i].size())) >= 0);
    CHECK(j.utime == 2000 * j.seq);
    CHECK(t.truth[i].utime == 2000 * t.truth[i].seq);
  }
  CHECK(t.truth.back().seq == 149);
  CHECK(once(args("platform_collision", {"sample_period_s=0.0011111"})).exit_code == 2);
}
