// Issue 19, findings 3 and 4 at the safety node, on an authenticating memq:// instance: a reset
// needs the operator's key and cannot be replayed; its interlock and the wrench stream see only
// authenticated wrenches, so a rogue's "no contact" wrench neither clears the interlock nor
// masks the real wrenches.
#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <vector>

#include "reflex/joints_t.hpp"
#include "reflex/reset_t.hpp"
#include "reflex/wrench_t.hpp"
#include "reflex/service/runtime.h"
#include "safety_node.h"

using namespace reflex;
using service::Authenticator;
using service::Source;

namespace {
std::string key_file(const std::string& tag, const std::string& body) {
  const std::string p = "/tmp/reflex_safety_auth_" + tag + "_" + std::to_string(getpid());
  std::ofstream(p) << body;
  chmod(p.c_str(), 0600);
  return p;
}
std::string all_keys(char base) {
  std::string s;
  const char* names[] = {"bridge", "estimator", "detector", "safety", "operator"};
  for (int i = 0; i < 5; ++i) s += std::string(names[i]) + " " + std::string(64, static_cast<char>(base + i)) + "\n";
  return s;
}

// Publishes msg signed by `a` (another process's authenticator) as raw bytes.
template <class T>
void publish_as(lcm::LCM& l, Authenticator& a, const char* ch, const T& msg) {
  std::vector<std::uint8_t> b(static_cast<std::size_t>(msg.getEncodedSize()) + service::kTrailerBytes);
  const int n = msg.encode(b.data(), 0, static_cast<int>(b.size()));
  const std::size_t m = a.sign(ch, b.data(), static_cast<std::size_t>(n));
  l.publish(ch, b.data(), static_cast<unsigned>(m));
}

reflex::wrench_t wrench(std::int64_t k, double fx) {
  reflex::wrench_t w{};
  w.utime = 1000 * k;
  w.seq = k;
  w.answers_seq = k;
  reflex::wrench_entry_t e{};
  e.method = "direct_ekf";
  e.wrench[0] = fx;
  e.threshold[0] = e.threshold[1] = 7.5;
  e.threshold[2] = 0.5;
  e.exceeded[0] = std::abs(fx) > 7.5;
  w.methods.push_back(e);
  w.n_methods = 1;
  return w;
}
}  // namespace

TEST_CASE("safety: resets only with the operator's key, once; interlock on authenticated wrenches",
          "[safety][auth]") {
  const service::KeyFile keys = service::load_key_file(key_file("ok", all_keys('a')));
  const service::KeyFile rogue_keys = service::load_key_file(key_file("rogue", all_keys('5')));
  lcm::LCM l("memq://");
  REQUIRE(l.good());
  service::attach_authenticator(l, std::make_unique<Authenticator>(keys, Source::kSafety));
  core::SafetyConfig cfg;
  cfg.reaction_duration_s = 0.01;
  safety::SafetyNode node(l, cfg, /*lockstep=*/true);
  Authenticator bridge(keys, Source::kBridge), det(keys, Source::kDetector);
  Authenticator rogue_det(rogue_keys, Source::kDetector), rogue_op(rogue_keys, Source::kOperator);
  auto drain = [&] {
    while (l.handleTimeout(0) > 0) {
    }
  };
  std::int64_t k = 0;
  // One sample: the bridge's joints, the detector's wrench, and the rogue's wrench for the next
  // sample saying "no contact" (finding 4: it used to make the real one look out of order).
  auto step = [&](double fx) {
    reflex::joints_t j{};
    j.utime = 1000 * k;
    j.seq = k;
    publish_as(l, bridge, service::channel::kJoints, j);
    publish_as(l, det, service::channel::kWrench, wrench(k, fx));
    publish_as(l, rogue_det, service::channel::kWrench, wrench(k + 1, 0.0));
    const reflex::wrench_t unsigned_w = wrench(k + 1, 0.0);
    l.publish(service::channel::kWrench, &unsigned_w);
    drain();
    ++k;
  };
  auto reset = [&](Authenticator* a) {
    reflex::reset_t r{};
    r.operator_name = "op";
    r.reason = "test";
    if (a) {
      publish_as(l, *a, service::channel::kReset, r);
    } else {
      l.publish(service::channel::kReset, &r);
    }
    drain();
  };
  const auto& n = node.machine().counters();
  for (int i = 0; i < 10; ++i) step(0.0);
  REQUIRE(node.machine().state() == core::SafetyState::kRun);
  for (int i = 0; i < 20; ++i) step(20.0);  // contact: reaction, then HOLD
  REQUIRE(node.machine().state() == core::SafetyState::kHold);
  CHECK(n.wrenches == 30);     // only the detector's
  CHECK(n.out_of_order == 0);  // the rogue's wrench one sample ahead never arrived
  // Resets from the rogue (its key, unsigned) are not even seen.
  reset(&rogue_op);
  reset(nullptr);
  CHECK(n.resets_accepted + n.resets_refused == 0);
  // The operator's reset while the authenticated wrench still shows contact: refused, although
  // the rogue's newest wrench says there is none.
  Authenticator op1(keys, Source::kOperator);
  reset(&op1);
  CHECK(n.resets_refused == 1);
  CHECK_THAT(node.machine().last_reset_result(), Catch::Contains("still sees contact"));
  for (int i = 0; i < 5; ++i) step(0.0);  // contact gone
  // Captured on the wire: the accepted reset.
  Authenticator op2(keys, Source::kOperator);
  reflex::reset_t r{};
  r.operator_name = "op";
  r.reason = "contact cleared";
  std::vector<std::uint8_t> wire(static_cast<std::size_t>(r.getEncodedSize()) + service::kTrailerBytes);
  const std::size_t len = op2.sign(service::channel::kReset, wire.data(),
                                   static_cast<std::size_t>(r.encode(wire.data(), 0, static_cast<int>(wire.size()))));
  l.publish(service::channel::kReset, wire.data(), static_cast<unsigned>(len));
  drain();
  CHECK(n.resets_accepted == 1);
  REQUIRE(node.machine().state() == core::SafetyState::kRun);
  // A new contact latches again; the captured reset replayed does not clear it.
  for (int i = 0; i < 20; ++i) step(20.0);
  REQUIRE(node.machine().state() == core::SafetyState::kHold);
  for (int i = 0; i < 5; ++i) step(0.0);
  l.publish(service::channel::kReset, wire.data(), static_cast<unsigned>(len));
  drain();
  CHECK(n.resets_accepted == 1);
  CHECK(node.machine().state() == core::SafetyState::kHold);
  const Authenticator* mine = service::authenticator(l);
  CHECK(mine->count(Authenticator::kReplayed) == 1);
  CHECK(mine->count(Authenticator::kBadMac) >= 56);  // rogue wrenches and the rogue reset
  service::forget_authenticator(l);
}
