// reflex::inproc::run on the shipped scenarios, in-process (memq://, no network).
#include <catch2/catch.hpp>

#include <unistd.h>

#include <map>
#include <string>
#include <vector>

#include "inproc.h"
#include "reflex/contact_t.hpp"
#include "reflex/imu_t.hpp"
#include "reflex/joints_t.hpp"
#include "reflex/safety_cmd_t.hpp"
#include "reflex/service/log_reader.h"
#include "reflex/state_t.hpp"
#include "reflex/truth_t.hpp"
#include "reflex/wrench_t.hpp"

namespace {

using namespace reflex;

std::string temp_dir() {
  char d[] = "/tmp/test_inproc.XXXXXX";
  REQUIRE(mkdtemp(d) != nullptr);
  return d;
}

inproc::Options options(const std::string& scenario, const std::string& log,
                        std::vector<std::string> sets = {}) {
  inproc::Files f;
  f.scenario = std::string(REFLEX_SOURCE_DIR) + "/config/scenarios/" + scenario + ".yaml";
  f.scenario_sets = std::move(sets);
  f.estimator_sets = {"service.input_timeout_ms=5000"};
  f.log_path = log;
  return inproc::load_options(f, REFLEX_SOURCE_DIR);
}

// A data message re-encoded with its wall-clock stamp zeroed (the only field that may differ).
template <class T>
std::vector<std::uint8_t> without_stamp(const std::vector<std::uint8_t>& raw) {
  T m;
  REQUIRE(m.decode(raw.data(), 0, static_cast<int>(raw.size())) >= 0);
  m.publish_mono_us = 0;
  std::vector<std::uint8_t> out(static_cast<std::size_t>(m.getEncodedSize()));
  REQUIRE(m.encode(out.data(), 0, static_cast<int>(out.size())) == static_cast<int>(out.size()));
  return out;
}

// channel -> messages (data channels, stamps zeroed), in log order
std::map<std::string, std::vector<std::vector<std::uint8_t>>> data_messages(const std::string& log) {
  std::map<std::string, std::vector<std::vector<std::uint8_t>>> out;
  service::LogReader r(log);
  service::LogEvent ev;
  while (r.next(ev)) {
    const std::string& c = ev.channel;
    if (c == "REFLEX_JOINTS") out[c].push_back(without_stamp<reflex::joints_t>(ev.data));
    if (c == "REFLEX_IMU") out[c].push_back(without_stamp<reflex::imu_t>(ev.data));
    if (c == "REFLEX_TRUTH") out[c].push_back(without_stamp<reflex::truth_t>(ev.data));
    if (c == "REFLEX_STATE") out[c].push_back(without_stamp<reflex::state_t>(ev.data));
    if (c == "REFLEX_WRENCH") out[c].push_back(without_stamp<reflex::wrench_t>(ev.data));
    if (c == "REFLEX_CONTACT") out[c].push_back(without_stamp<reflex::contact_t>(ev.data));
    if (c == "REFLEX_SAFETY") out[c].push_back(without_stamp<reflex::safety_cmd_t>(ev.data));
  }
  return out;
}

}  // namespace

TEST_CASE("inproc: every sample answered in lockstep, the log complete and readable") {
  const std::string dir = temp_dir();
  const std::string log = dir + "/run.lcmlog";
  const inproc::Result r = inproc::run(options("platform_collision", log));
  CHECK(r.exit_code == 0);
  CHECK(r.samples == 1200);  // duration_s 1.2
  REQUIRE(r.log_complete);
  CHECK(r.log_error.empty());
  CHECK(access((log + ".partial").c_str(), F_OK) != 0);  // renamed, nothing half-written left

  service::LogReader rd(log);
  service::LogEvent ev;
  std::int64_t n = 0, joints = 0;
  std::map<std::int64_t, int> answers;  // joints seq -> safety commands answering it
  int stops = 0;
  while (rd.next(ev)) {
    CHECK(ev.eventnum == n);
    ++n;
    if (ev.channel == "REFLEX_JOINTS") ++joints;
    if (ev.channel == "REFLEX_SAFETY") {
      reflex::safety_cmd_t c;
      REQUIRE(c.decode(ev.data.data(), 0, static_cast<int>(ev.data.size())) >= 0);
      ++answers[c.answers_seq];
      if (c.mode != reflex::safety_cmd_t::RUN) ++stops;
    }
  }
  CHECK(n == r.events);
  CHECK(joints == 1200);
  for (std::int64_t k = 0; k < joints; ++k) CHECK(answers[k] == 1);  // each exactly once
  CHECK(stops > 0);  // the collision was reacted to
  unlink(log.c_str());
  rmdir(dir.c_str());
}

TEST_CASE("inproc: two runs give the same messages (all but the wall-clock stamps)") {
  const std::string dir = temp_dir();
  const std::string a = dir + "/a.lcmlog", b = dir + "/b.lcmlog";
  inproc::run(options("chain_clamping", a));
  inproc::run(options("chain_clamping", b));
  const auto ma = data_messages(a), mb = data_messages(b);
  CHECK(ma.size() == 7);  // joints, IMU, truth, state, wrench, contact, safety
  for (const auto& [ch, msgs] : ma) {
    INFO(ch);
    REQUIRE(mb.count(ch) == 1);
    REQUIRE(msgs.size() == mb.at(ch).size());
    for (std::size_t i = 0; i < msgs.size(); ++i) {
      INFO("message " << i);
      REQUIRE(msgs[i] == mb.at(ch)[i]);
    }
  }
  unlink(a.c_str());
  unlink(b.c_str());
  rmdir(dir.c_str());
}

TEST_CASE("inproc: a log that cannot be created fails before the run, nothing written") {
  const std::string log = "/nonexistent-dir-reflex/run.lcmlog";
  CHECK_THROWS_WITH(inproc::run(options("platform_collision", log)),
                    Catch::Contains("cannot create /nonexistent-dir-reflex/run.lcmlog.partial"));
}

TEST_CASE("inproc: a config error names the file") {
  inproc::Files f;
  f.scenario = std::string(REFLEX_SOURCE_DIR) + "/config/scenarios/platform_collision.yaml";
  f.safety_sets = {"no_such_key=1"};
  CHECK_THROWS_WITH(inproc::load_options(f, REFLEX_SOURCE_DIR), Catch::Contains("no_such_key"));
}

TEST_CASE("inproc: a trajectory the bridge refuses fails at start-up, no log file left") {
  const std::string dir = temp_dir();
  const std::string log = dir + "/run.lcmlog";
  CHECK_THROWS_WITH(inproc::run(options("contact_free_rectangle", log, {"trajectory.size_m=[0.9, 0.9]"})),
                    Catch::Contains("refused"));
  CHECK(access(log.c_str(), F_OK) != 0);
  CHECK(access((log + ".partial").c_str(), F_OK) != 0);
  rmdir(dir.c_str());
}
