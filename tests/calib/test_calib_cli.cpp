// reflex-calib command line: success writes a loadable fragment; every bad-input class (missing
// channel, short log, non-exciting motion, unwritable output; a missing, empty, truncated,
// corrupt or foreign log) exits != 0, names what is missing and writes nothing.
#include <catch2/catch.hpp>

#include <sys/stat.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "reflex/calib/cli.h"
#include "reflex/joints_t.hpp"
#include "reflex/status_t.hpp"
#include "synth.h"
#include "../lcmtypes/lcm_layout.h"

using namespace reflex;
using namespace reflex::calib;

namespace {

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

struct Run {
  int rc;
  std::string out, err;
};

Run cli(std::vector<std::string> args) {
  args.insert(args.begin(), "reflex-calib");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  std::ostringstream out, err;
  const int rc = run_cli(static_cast<int>(argv.size()), argv.data(), out, err);
  return {rc, out.str(), err.str()};
}

std::string robot_file() {
  const std::string p = test::tmp_path("robot.yaml");
  std::ofstream(p) << "name: calib_test\nimu:\n  position_m: [0, 0, -0.097]\n";
  return p;
}

std::string log_file(const std::string& name, const test::SynthOptions& so) {
  const std::string p = test::tmp_path(name);
  test::write_synthetic_log(p, test::robot_with_imu({75, 54, -97}, {2.2, 3.1, 2.8}), so);
  return p;
}

// Refused on the input: exit 1, the message naming `named`, no output file.
void check_refused(const Run& r, const char* named, const std::string& out) {
  CHECK(r.rc == 1);
  CHECK(r.err.find(named) != std::string::npos);
  CHECK_FALSE(exists(out));
}

}  // namespace

TEST_CASE("cli: --help and usage errors", "[cli]") {
  CHECK(cli({"--help"}).rc == 0);
  CHECK(cli({"imu", "--help"}).out.find("reflex-calib imu") != std::string::npos);
  CHECK(cli({}).rc == 2);
  CHECK(cli({"bogus"}).rc == 2);
  CHECK(cli({"imu", "--log", "x.lcm", "--out", "y.yaml"}).rc == 2);  // no --robot
  CHECK(cli({"imu", "--log", "x", "--robot", "r", "--out", "y", "--nope"}).rc == 2);
}

TEST_CASE("cli: imu and dynamics write loadable fragments", "[cli]") {
  test::SynthOptions so;
  so.duration_s = 8.0;
  const std::string log = log_file("ok.lcm", so), robot = robot_file();
  const std::string out_imu = test::tmp_path("imu.yaml"), out_dyn = test::tmp_path("dyn.yaml");
  Run r = cli({"imu", "--log", log, "--robot", robot, "--out", out_imu, "--quiet"});
  INFO(r.out << r.err);
  REQUIRE(r.rc == 0);
  YAML::Node n = YAML::LoadFile(out_imu);
  CHECK(n["imu"]["position_m"][0].as<double>() == Approx(0.075).margin(1e-6));
  CHECK(n["imu"]["position_m"][1].as<double>() == Approx(0.054).margin(1e-6));
  CHECK(n["imu"]["position_m"][2].as<double>() == Approx(-0.097).margin(1e-12));
  CHECK(n["imu"]["euler_xyz_deg"][2].as<double>() == Approx(2.8).margin(1e-5));
  r = cli({"dynamics", "--log", log, "--robot", robot, "--out", out_dyn, "--quiet"});
  INFO(r.out << r.err);
  REQUIRE(r.rc == 0);
  n = YAML::LoadFile(out_dyn);
  CHECK(n["dynamics"]["inertial"].size() == 5);
  CHECK(n["dynamics"]["friction"].size() == 3);
  CHECK(n["dynamics"]["friction"][1][1].as<double>() == Approx(0.2236).epsilon(1e-5));
  for (const auto& p : {log, robot, out_imu, out_dyn}) std::remove(p.c_str());
}

TEST_CASE("cli bad input: missing channel", "[cli][bad]") {
  test::SynthOptions so;
  so.duration_s = 6.0;
  so.write_imu = false;
  const std::string log = log_file("noimu.lcm", so), robot = robot_file();
  const std::string out = test::tmp_path("missing.yaml");
  Run r = cli({"imu", "--log", log, "--robot", robot, "--out", out});
  check_refused(r, "REFLEX_IMU", out);
  so.write_imu = true;
  so.write_joints = false;
  const std::string log2 = log_file("nojoints.lcm", so);
  for (const char* cmd : {"imu", "dynamics"}) {
    r = cli({cmd, "--log", log2, "--robot", robot, "--out", out});
    check_refused(r, "REFLEX_JOINTS", out);
  }
  // Ground truth exists in sim logs only.
  so.write_joints = true;
  so.write_truth = false;
  const std::string log3 = log_file("notruth.lcm", so);
  r = cli({"dynamics", "--log", log3, "--robot", robot, "--out", out, "--signals", "truth"});
  check_refused(r, "REFLEX_TRUTH", out);
  CHECK(cli({"dynamics", "--log", log3, "--robot", robot, "--out", out, "--signals", "imu"}).rc == 2);
  std::remove(log3.c_str());
  r = cli({"thresholds", "--log", log2, "--out", out});
  check_refused(r, "REFLEX_WRENCH", out);
  r = cli({"imu", "--log", test::tmp_path("does_not_exist.lcm"), "--robot", robot, "--out", out});
  CHECK(r.rc == 1);
  CHECK(r.err.find("cannot open") != std::string::npos);
  for (const auto& p : {log, log2, robot}) std::remove(p.c_str());
}

TEST_CASE("cli bad input: short log", "[cli][bad]") {
  test::SynthOptions so;
  so.duration_s = 1.0;
  const std::string log = log_file("short.lcm", so), robot = robot_file();
  const std::string out = test::tmp_path("short.yaml");
  for (const char* cmd : {"imu", "dynamics"}) {
    const Run r = cli({cmd, "--log", log, "--robot", robot, "--out", out});
    INFO(r.err);
    check_refused(r, "too short", out);
  }
  for (const auto& p : {log, robot}) std::remove(p.c_str());
}

TEST_CASE("cli bad input: motion not exciting enough", "[cli][bad]") {
  const std::string robot = robot_file(), out = test::tmp_path("flat.yaml");
  test::SynthOptions so;
  so.duration_s = 6.0;
  so.phi_scale = 0.0;  // pure translation: the lever arm is invisible
  const std::string log = log_file("norot.lcm", so);
  Run r = cli({"imu", "--log", log, "--robot", robot, "--out", out});
  INFO(r.err);
  CHECK(r.rc == 1);
  CHECK(r.err.find("not exciting enough") != std::string::npos);
  CHECK(r.err.find("(E)p_S") != std::string::npos);
  CHECK_FALSE(exists(out));
  so.motion_scale = 0.0;  // at rest: regressor rank-deficient
  so.phi_scale = 1.0;
  const std::string log2 = log_file("rest.lcm", so);
  r = cli({"dynamics", "--log", log2, "--robot", robot, "--out", out});
  INFO(r.err);
  check_refused(r, "not exciting enough", out);
  for (const auto& p : {log, log2, robot}) std::remove(p.c_str());
}

TEST_CASE("cli bad input: unwritable output", "[cli][bad]") {
  test::SynthOptions so;
  so.duration_s = 6.0;
  const std::string log = log_file("okw.lcm", so), robot = robot_file();
  const std::string out = test::tmp_path("no_such_dir") + "/imu.yaml";
  for (const char* cmd : {"imu", "dynamics"}) {
    const Run r = cli({cmd, "--log", log, "--robot", robot, "--out", out});
    check_refused(r, "cannot be written", out);
  }
  for (const auto& p : {log, robot}) std::remove(p.c_str());
}

namespace {

std::string file_bytes(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string write_bytes(const std::string& name, const std::string& bytes) {
  const std::string p = test::tmp_path(name);
  std::ofstream(p, std::ios::binary) << bytes;
  return p;
}

// Every log-reading command on `log`: exit 1, the message contains each of `says`, no output.
void expect_refused(const std::string& log, const std::string& robot,
                    std::initializer_list<std::string> says) {
  const std::string out = test::tmp_path("refused.yaml");
  for (const char* cmd : {"imu", "dynamics", "thresholds"}) {
    std::vector<std::string> args = {cmd, "--log", log, "--out", out};
    if (std::string(cmd) != "thresholds") args.insert(args.end(), {"--robot", robot});
    const Run r = cli(args);
    INFO(cmd << ": " << r.err);
    CHECK(r.rc == 1);
    CHECK_THAT(r.err, Catch::Contains(log));
    for (const auto& s : says) CHECK_THAT(r.err, Catch::Contains(s));
    CHECK_THAT(r.err, Catch::Contains("no output written"));
    CHECK_FALSE(exists(out));
  }
}

}  // namespace

TEST_CASE("cli bad input: missing, empty, truncated, corrupt or foreign log", "[cli][bad]") {
  const std::string robot = robot_file();
  test::SynthOptions so;
  so.duration_s = 0.2;
  const std::string good_path = log_file("good_short.lcm", so);
  const std::string good = file_bytes(good_path);
  std::remove(good_path.c_str());
  REQUIRE(good.size() > 1000);

  SECTION("missing") {
    expect_refused(test::tmp_path("no_such.lcm"), robot, {"cannot open LCM log", "no such file"});
  }
  SECTION("a directory") { expect_refused("/tmp", robot, {"cannot open LCM log", "is a directory"}); }
  SECTION("empty") {
    const std::string p = write_bytes("empty.lcm", "");
    expect_refused(p, robot, {"empty file (0 bytes)"});
    std::remove(p.c_str());
  }
  SECTION("truncated inside the last event") {
    const std::string p = write_bytes("truncated.lcm", good.substr(0, good.size() - 10));
    expect_refused(p, robot, {"truncated at byte", "--allow-truncated"});
    std::remove(p.c_str());
  }
  SECTION("truncated inside an event header") {
    const std::string p = write_bytes("truncated_header.lcm", good + good.substr(0, 20));
    expect_refused(p, robot, {"truncated at byte " + std::to_string(good.size()), "incomplete event header"});
    std::remove(p.c_str());
  }
  SECTION("random bytes") {
    std::mt19937 rng(7);
    std::string noise(4096, '\0');
    for (char& c : noise) c = static_cast<char>(rng());
    const std::string p = write_bytes("random.lcm", noise);
    expect_refused(p, robot, {"not an LCM log (no event sync word 0xEDA1DA01 at byte 0"});
    std::remove(p.c_str());
  }
  SECTION("garbage after the events") {
    const std::string p = write_bytes("garbage.lcm", good + std::string(64, 'x'));
    expect_refused(p, robot, {"corrupt at byte " + std::to_string(good.size())});
    std::remove(p.c_str());
  }
  SECTION("a lying data length in the middle") {
    // The second event claims 0x7fffffff bytes (LCM's reader overflows its allocation size).
    const std::size_t at = 28 + 13 + static_cast<std::size_t>(reflex::joints_t{}.getEncodedSize());
    std::string bad = good;
    REQUIRE(bad.compare(at, 4, "\xED\xA1\xDA\x01") == 0);
    for (int i = 0; i < 4; ++i) bad[at + 24 + i] = static_cast<char>(i == 0 ? 0x7f : 0xff);
    const std::string p = write_bytes("lying.lcm", bad);
    expect_refused(p, robot, {"corrupt at byte " + std::to_string(at), "2147483647 bytes"});
    std::remove(p.c_str());
  }
  SECTION("foreign: a valid log without the needed channels") {
    std::string log;
    reflex::status_t st{};
    st.service = "other_app";
    std::vector<std::uint8_t> buf(static_cast<std::size_t>(st.getEncodedSize()));
    st.encode(buf.data(), 0, static_cast<int>(buf.size()));
    for (int i = 0; i < 50; ++i) {
      reflex::lcm_layout::append_log_event(log, i, 1000 * i, "OTHER_STATUS", buf.data(), buf.size());
      // and a foreign type on the channels the calibration reads
      for (const char* ch : {"REFLEX_JOINTS", "REFLEX_IMU", "REFLEX_WRENCH"})
        reflex::lcm_layout::append_log_event(log, i, 1000 * i, ch, buf.data(), buf.size());
    }
    const std::string p = write_bytes("foreign.lcm", log);
    const std::string out = test::tmp_path("foreign.yaml");
    for (const char* cmd : {"imu", "dynamics"}) {
      const Run r = cli({cmd, "--log", p, "--robot", robot, "--out", out});
      INFO(r.err);
      CHECK(r.rc == 1);
      CHECK_THAT(r.err, Catch::Contains("has no REFLEX_JOINTS messages"));
      CHECK_FALSE(exists(out));
    }
    const Run r = cli({"thresholds", "--log", p, "--out", out});
    INFO(r.err);
    CHECK(r.rc == 1);
    // the one derivation's wording (services/detector/threshold_logs.cpp), as `reflex scenario
    // suite` and the old `reflex-detector derive-thresholds` said it
    CHECK_THAT(r.err, Catch::Contains(p + ": channel REFLEX_WRENCH has 50 message(s) but none decodes"));
    CHECK_FALSE(exists(out));
    std::remove(p.c_str());
  }
  std::remove(robot.c_str());
}

TEST_CASE("cli: --allow-truncated calibrates from the events before a cut last event", "[cli]") {
  test::SynthOptions so;
  so.duration_s = 6.0;
  const std::string full = log_file("cut_full.lcm", so), robot = robot_file();
  const std::string bytes = file_bytes(full);
  const std::string log = write_bytes("cut.lcm", bytes.substr(0, bytes.size() - 5));
  const std::string out = test::tmp_path("cut.yaml");
  Run r = cli({"imu", "--log", log, "--robot", robot, "--out", out, "--quiet"});
  CHECK(r.rc == 1);
  CHECK_FALSE(exists(out));
  r = cli({"imu", "--log", log, "--robot", robot, "--out", out, "--quiet", "--allow-truncated"});
  INFO(r.out << r.err);
  CHECK(r.rc == 0);
  CHECK_THAT(r.out, Catch::Contains("warning") && Catch::Contains("truncated at byte"));
  CHECK(YAML::LoadFile(out)["imu"]["position_m"][0].as<double>() == Approx(0.075).margin(1e-5));
  for (const auto& p : {full, log, robot, out}) std::remove(p.c_str());
}

TEST_CASE("cli: imu-model evaluates eqs. (8)-(9) on the logged states, gravity from the robot file",
          "[cli]") {
  // Known answer: the robot at rest (home pose, turned about z only), sensor rolled 10 deg about
  // x and 5 mm off E's origin: no rate, the specific force is -g rotated into S, i.e.
  // Rx(10 deg)^T [0, 0, 9.7] = [0, 9.7 sin 10 deg, 9.7 cos 10 deg] for g = [0, 0, -9.7].
  test::SynthOptions so;
  so.duration_s = 0.05;
  so.motion_scale = 0.0;
  const std::string log = test::tmp_path("rest.lcm");
  test::write_synthetic_log(log, test::robot_with_imu({5, 0, -97}, {0, 0, 0}), so);
  const std::string robot = test::tmp_path("robot_g.yaml");
  std::ofstream(robot) << "name: g_test\nimu:\n  position_m: [0.005, 0, -0.097]\n"
                          "  euler_xyz_deg: [10, 0, 0]\ndynamics:\n  gravity_mps2: [0, 0, -9.7]\n";
  const std::string out_csv = test::tmp_path("signals.csv");
  const Run r = cli({"imu-model", "--log", log, "--robot", robot, "--out", out_csv, "--quiet"});
  INFO(r.out << r.err);
  REQUIRE(r.rc == 0);
  std::ifstream in(out_csv);
  std::string line;
  std::getline(in, line);
  CHECK(line == "utime_us,f_x_mps2,f_y_mps2,f_z_mps2,omega_x_radps,omega_y_radps,omega_z_radps");
  const double s = std::sin(10.0 * core::kDegToRad), c = std::cos(10.0 * core::kDegToRad);
  int rows = 0;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::vector<double> v;
    while (std::getline(ss, cell, ',')) v.push_back(std::stod(cell));
    REQUIRE(v.size() == 7);
    CHECK(v[1] == Approx(0.0).margin(1e-12));
    CHECK(v[2] == Approx(9.7 * s).epsilon(1e-12));
    CHECK(v[3] == Approx(9.7 * c).epsilon(1e-12));
    for (int k = 4; k < 7; ++k) CHECK(v[k] == Approx(0.0).margin(1e-12));
    ++rows;
  }
  CHECK(rows == 50);
  // without REFLEX_TRUTH: refused, naming the channel, nothing written
  so.write_truth = false;
  const std::string no_truth = test::tmp_path("no_truth.lcm"), out2 = test::tmp_path("signals2.csv");
  test::write_synthetic_log(no_truth, test::robot_with_imu({5, 0, -97}, {0, 0, 0}), so);
  const Run bad = cli({"imu-model", "--log", no_truth, "--robot", robot, "--out", out2});
  CHECK(bad.rc == 1);
  CHECK(bad.err.find("REFLEX_TRUTH") != std::string::npos);
  CHECK_FALSE(exists(out2));
}
