// Message authentication (services/common auth.h): key files, MAC, source per channel, replay and
// second-session rejection, and the authenticating subscription of a real LCM instance (memq).
#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include "reflex/channels.h"
#include "reflex/joints_t.hpp"
#include "reflex/service/auth.h"
#include "reflex/service/runtime.h"

using namespace reflex::service;

namespace {
std::string write_keys(const std::string& name, const std::string& body, mode_t mode = 0600) {
  const std::string p = "/tmp/reflex_test_auth_" + std::to_string(getpid()) + "_" + name;
  std::ofstream(p) << body;
  chmod(p.c_str(), mode);
  return p;
}
std::string hex(char c) { return std::string(64, c); }
const std::string kAll = "bridge " + hex('1') + "\nestimator " + hex('2') + "\ndetector " +
                         hex('3') + "\nsafety " + hex('4') + "\noperator " + hex('5') + "\n";

struct Msg {
  std::vector<std::uint8_t> b;
  std::size_t n = 0;
};
Msg signed_msg(Authenticator& a, const char* ch, const std::string& body) {
  Msg m;
  m.b.resize(body.size() + kTrailerBytes);
  std::memcpy(m.b.data(), body.data(), body.size());
  m.n = a.sign(ch, m.b.data(), body.size());
  return m;
}
}  // namespace

TEST_CASE("key file: parsed, and refused with file, line and reason", "[auth]") {
  const KeyFile k = load_key_file(write_keys("ok", "# c\n" + kAll + "window_ms 500\n"));
  CHECK(k.have[static_cast<int>(Source::kSafety)]);
  CHECK(k.key[static_cast<int>(Source::kBridge)][0] == 0x11);
  CHECK(k.window_us == 500000);
  auto msg = [](const std::string& path) {
    try {
      load_key_file(path);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  CHECK_THAT(msg(write_keys("mode", kAll, 0644)), Catch::Contains("mode 0644") && Catch::Contains("0600"));
  CHECK_THAT(msg(write_keys("hex", "bridge " + std::string(64, 'g') + "\n")), Catch::Contains(":1: bridge: not a hex digit"));
  CHECK_THAT(msg(write_keys("short", "safety abcd\n")), Catch::Contains("expected 64 hex digits"));
  CHECK_THAT(msg(write_keys("unk", kAll + "robot " + hex('6') + "\n")), Catch::Contains(":6: unknown entry 'robot'"));
  CHECK_THAT(msg(write_keys("twice", kAll + "bridge " + hex('6') + "\n")), Catch::Contains("key given twice"));
  CHECK_THAT(msg("/nonexistent/keys"), Catch::Contains("cannot be read"));
  CHECK_THROWS_WITH(Authenticator(load_key_file(write_keys("nobridge", "safety " + hex('4') + "\n")), Source::kBridge),
                    Catch::Contains("no key for 'bridge'"));
}

TEST_CASE("auth: only the channel's source with the right key, once, in one session", "[auth]") {
  const KeyFile keys = load_key_file(write_keys("all", kAll));
  Authenticator bridge(keys, Source::kBridge), est(keys, Source::kEstimator), rx(keys, Source::kSafety);
  const int joints = rx.channel_slot("REFLEX_JOINTS");
  const int state = rx.channel_slot("REFLEX_STATE");
  std::size_t len = 0;
  Source src = Source::kNone;
  const std::string body = "a joints message body";

  Msg m = signed_msg(bridge, "REFLEX_JOINTS", body);
  REQUIRE(m.n == body.size() + kTrailerBytes);
  REQUIRE(rx.verify(joints, m.b.data(), m.n, 1000, &len, &src) == Authenticator::kOk);
  CHECK(len == body.size());
  CHECK(src == Source::kBridge);
  // The same datagram again (a replay, or a duplicate on the wire).
  CHECK(rx.verify(joints, m.b.data(), m.n, 1001, &len, &src) == Authenticator::kReplayed);
  // One flipped bit anywhere: body, counter, MAC.
  for (std::size_t at : {std::size_t{0}, body.size() + 16, m.n - 1}) {
    Msg t = signed_msg(bridge, "REFLEX_JOINTS", body);
    t.b[at] ^= 0x01;
    CHECK(rx.verify(joints, t.b.data(), t.n, 1002, &len, &src) == Authenticator::kBadMac);
  }
  // Bound to the channel: the bridge's joints replayed as a state message.
  Msg s = signed_msg(bridge, "REFLEX_JOINTS", body);
  CHECK(rx.verify(state, s.b.data(), s.n, 1003, &len, &src) == Authenticator::kWrongSource);
  // The estimator may not publish joints; its own channel is fine.
  Msg e = signed_msg(est, "REFLEX_JOINTS", body);
  CHECK(rx.verify(joints, e.b.data(), e.n, 1004, &len, &src) == Authenticator::kWrongSource);
  Msg e2 = signed_msg(est, "REFLEX_STATE", body);
  CHECK(rx.verify(state, e2.b.data(), e2.n, 1005, &len, &src) == Authenticator::kOk);
  // A stranger's key: same source byte, another key.
  const KeyFile other = load_key_file(write_keys("other", "bridge " + hex('9') + "\n"));
  Authenticator rogue(other, Source::kBridge);
  Msg r = signed_msg(rogue, "REFLEX_JOINTS", body);
  CHECK(rx.verify(joints, r.b.data(), r.n, 1006, &len, &src) == Authenticator::kBadMac);
  // No trailer at all.
  CHECK(rx.verify(joints, reinterpret_cast<const std::uint8_t*>(body.data()), body.size(), 1007, &len, &src) ==
        Authenticator::kNoTrailer);
  CHECK(rx.count(Authenticator::kOk) == 2);
  CHECK(rx.rejected() == 8);  // replayed 1, bad MAC 4, wrong source 2, no trailer 1
}

TEST_CASE("allowed sources: the channel list's publisher column, as enforced before it", "[auth]") {
  const auto b = [](Source s) { return 1u << static_cast<unsigned>(s); };
  // What auth.cpp enforced by hand before the column existed (its if-chain, docs/security.md).
  const std::map<std::string, std::uint32_t> before = {
      {"REFLEX_JOINTS", b(Source::kBridge)},
      {"REFLEX_IMU", b(Source::kBridge)},
      {"REFLEX_TRUTH", b(Source::kBridge)},
      {"REFLEX_STATE", b(Source::kEstimator)},
      {"REFLEX_WRENCH", b(Source::kDetector)},
      {"REFLEX_CONTACT", b(Source::kDetector)},
      {"REFLEX_SAFETY", b(Source::kSafety)},
      {"REFLEX_RESET", b(Source::kOperator)},
      {"REFLEX_STATUS", b(Source::kBridge) | b(Source::kEstimator) | b(Source::kDetector) | b(Source::kSafety)},
  };
  std::map<std::string, std::uint32_t> now;
  for (const auto& e : channel::kAll) now[e.channel] = allowed_sources(e.channel);
  for (const auto& [ch, bits] : before) {
    INFO(ch);
    REQUIRE(now.count(ch) == 1);
    CHECK(now.at(ch) == bits);
  }
  // Every channel of the list (a new one too): exactly its named publishers, by name.
  for (const auto& e : channel::kAll) {
    INFO(e.channel << " publishers " << e.publishers);
    std::uint32_t bits = 0;
    std::stringstream names(e.publishers);
    for (std::string n; std::getline(names, n, ',');) {
      Source s;
      REQUIRE(source_from_name(n, &s));
      bits |= b(s);
    }
    CHECK(allowed_sources(e.channel) == bits);
    CHECK(e.sources == bits);
  }
  // Outside the list: nobody (dropped by an authenticating receiver).
  for (const std::string ch : {"REFLEX_NOT_LISTED", "REFLEX_JOINTS_", "REFLEX_JOINT", "reflex_joints", ""}) {
    INFO(ch);
    bool listed = false;
    for (const auto& e : channel::kAll) listed = listed || ch == e.channel;
    REQUIRE_FALSE(listed);
    CHECK(allowed_sources(ch) == 0u);
  }
}

TEST_CASE("auth: on every channel of the list, its publishers pass and every other source is refused", "[auth]") {
  const KeyFile keys = load_key_file(write_keys("every", kAll));
  Authenticator rx(keys, Source::kNone);
  std::size_t len = 0;
  Source src = Source::kNone;
  std::int64_t now = 0;
  int refused = 0;
  for (const auto& e : channel::kAll) {
    const int slot = rx.channel_slot(e.channel);
    for (int i = 1; i < kNumSources; ++i) {
      const auto s = static_cast<Source>(i);
      INFO(e.channel << " signed by " << source_name(s));
      Authenticator tx(keys, s);
      Msg m = signed_msg(tx, e.channel, "a message body");
      const bool listed = (allowed_sources(e.channel) >> i) & 1u;
      const int v = rx.verify(slot, m.b.data(), m.n, now += 1000000, &len, &src);
      if (listed) {
        CHECK(v == Authenticator::kOk);
        CHECK(src == s);
      } else {
        CHECK(v == Authenticator::kWrongSource);
        ++refused;
      }
    }
  }
  CHECK(refused == channel::kCount * (kNumSources - 1) - [] {
    int n = 0;
    for (const auto& e : channel::kAll)
      for (std::uint32_t x = e.sources; x != 0; x &= x - 1) ++n;
    return n;
  }());
  CHECK(rx.count(Authenticator::kWrongSource) == refused);
}

TEST_CASE("auth: a second session is dropped and named; takeover after silence, never back", "[auth]") {
  KeyFile keys = load_key_file(write_keys("all2", kAll));
  keys.takeover_us = 500000;
  Authenticator a(keys, Source::kBridge), b(keys, Source::kBridge), rx(keys, Source::kSafety);
  const int slot = rx.channel_slot("REFLEX_JOINTS");
  std::size_t len;
  Source src;
  Msg a1 = signed_msg(a, "REFLEX_JOINTS", "sample 1");
  REQUIRE(rx.verify(slot, a1.b.data(), a1.n, 0, &len, &src) == Authenticator::kOk);
  Msg b1 = signed_msg(b, "REFLEX_JOINTS", "sample 1 again");
  CHECK(rx.verify(slot, b1.b.data(), b1.n, 1000, &len, &src) == Authenticator::kSecondSession);
  CHECK_THAT(rx.note(), Catch::Contains("second bridge session") && Catch::Contains("REFLEX_JOINTS"));
  // a falls silent for longer than takeover: b is followed from now on.
  Msg b2 = signed_msg(b, "REFLEX_JOINTS", "sample 2");
  CHECK(rx.verify(slot, b2.b.data(), b2.n, 600000, &len, &src) == Authenticator::kOk);
  // a's later messages (a replayed recording of it, too) are refused: a retired session.
  Msg a2 = signed_msg(a, "REFLEX_JOINTS", "sample 2");
  CHECK(rx.verify(slot, a2.b.data(), a2.n, 2000000, &len, &src) == Authenticator::kReplayed);
}

TEST_CASE("auth: a wall time outside the window is refused (an old recording)", "[auth]") {
  KeyFile keys = load_key_file(write_keys("all3", kAll));
  keys.window_us = 2000;  // 2 ms
  Authenticator tx(keys, Source::kOperator), rx(keys, Source::kSafety);
  const int slot = rx.channel_slot("REFLEX_RESET");
  Msg m = signed_msg(tx, "REFLEX_RESET", "reset please");
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::size_t len;
  Source src;
  CHECK(rx.verify(slot, m.b.data(), m.n, 0, &len, &src) == Authenticator::kStaleTime);
}

TEST_CASE("authenticating LCM instance: handlers see only authenticated messages", "[auth]") {
  CommonFlags f;
  f.lcm_url = "memq://";
  f.keys_path = write_keys("lcm", kAll);
  auto lcm = make_lcm(f, "test", Source::kBridge);
  Authenticator* a = authenticator(*lcm);
  REQUIRE(a != nullptr);
  struct H {
    int n = 0;
    std::int64_t seq = -1;
    Source src = Source::kNone;
    void on(const lcm::ReceiveBuffer* rb, const std::string&) {
      reflex::joints_t j;
      if (decode(rb, j)) seq = j.seq;
      src = current_source();
      ++n;
    }
  } h;
  subscribe(*lcm, "REFLEX_JOINTS", &H::on, &h);
  StatusPublisher status(*lcm, "bridge");
  reflex::joints_t j{};
  j.seq = 42;
  std::vector<std::uint8_t> buf;
  REQUIRE(publish_encoded(*lcm, "REFLEX_JOINTS", j, buf));  // signed as the bridge
  lcm->publish("REFLEX_JOINTS", &j);                        // plain LCM: unauthenticated
  for (int k = 0; k < 2; ++k) REQUIRE(poll(*lcm, 100000));
  CHECK(h.n == 1);
  CHECK(h.seq == 42);
  CHECK(h.src == Source::kBridge);
  CHECK(current_source() == Source::kNone);
  CHECK(a->count(Authenticator::kNoTrailer) == 1);
  // The status carries the verdict counters and names the rejection.
  status.publish();
  const auto& m = status.msg();
  bool found = false;
  for (int i = 0; i < m.n_counters; ++i)
    if (m.counter_names[i] == "auth_unauthenticated") found = m.counter_values[i] == 1;
  CHECK(found);
}
