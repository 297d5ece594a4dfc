// Stream plausibility (core/stream_guard.h): one junk message costs itself, duplicates and old
// messages are counted, a second interleaved progression is named, a restarted stream re-anchors.
#include <catch2/catch.hpp>

#include <cstring>

#include "reflex/core/stream_guard.h"

using namespace reflex::core;

namespace {
// n samples of a 1 kHz stream from seq k0 (utime = 1000 seq), all expected accepted.
void feed(StreamGuard& g, std::int64_t k0, int n) {
  for (std::int64_t k = k0; k < k0 + n; ++k) REQUIRE(g.check(k, 1000 * k) == StreamVerdict::kAccept);
}
}  // namespace

TEST_CASE("stream guard: a far-ahead junk message is rejected and the stream goes on", "[stream]") {
  StreamGuard g;
  feed(g, 100, 20);
  // A valid fingerprint with junk values (issue 19): seq 1e18, utime 8e18.
  REQUIRE(g.check(1000000000000000000LL, 8000000000000000000LL) == StreamVerdict::kImplausible);
  // Within the absolute range but far ahead of the stream (window: 1000 samples, 1 s).
  REQUIRE(g.check(120 + 5000, 1000 * 120) == StreamVerdict::kImplausible);
  REQUIRE(g.check(121, 1000 * 121 + 5000000) == StreamVerdict::kImplausible);
  REQUIRE(g.check(-1, 1000) == StreamVerdict::kImplausible);
  // The next valid sample is accepted: the junk never moved the stream.
  REQUIRE(g.check(120, 120000) == StreamVerdict::kAccept);
  REQUIRE(g.seq() == 120);
  REQUIRE(g.utime_us() == 120000);
  REQUIRE(g.counters().implausible == 4);
  REQUIRE(g.counters().restarts == 0);
  REQUIRE(g.counters().second_stream == 0);
  char buf[400];
  g.describe(buf, sizeof buf, "REFLEX_JOINTS");
  REQUIRE(std::strstr(buf, "REFLEX_JOINTS: 4 implausible") != nullptr);
  REQUIRE(std::strstr(buf, "seq -1 utime 1000 us, stream at seq 119 utime 119000 us") != nullptr);
}

TEST_CASE("stream guard: duplicates and old messages are counted, seq and utime must agree",
          "[stream]") {
  StreamGuard g;
  feed(g, 0, 10);
  REQUIRE(g.check(9, 9000) == StreamVerdict::kDuplicate);    // a duplicated datagram
  REQUIRE(g.check(7, 7000) == StreamVerdict::kOutOfOrder);   // an old one
  REQUIRE(g.check(9, 9500) == StreamVerdict::kImplausible);  // same seq, another time
  REQUIRE(g.check(10, 9000) == StreamVerdict::kImplausible); // ahead in seq, behind in time
  REQUIRE(g.check(10, 10000) == StreamVerdict::kAccept);
  REQUIRE(g.check(15, 15000) == StreamVerdict::kAccept);     // a gap is the caller's business
  REQUIRE(g.counters().duplicates == 1);
  REQUIRE(g.counters().out_of_order == 1);
  REQUIRE(g.counters().implausible == 2);
  REQUIRE(g.counters().accepted == 12);
  REQUIRE(g.rejected() == 4);
}

TEST_CASE("stream guard: an interleaved second stream is named, not fused", "[stream]") {
  StreamGuard g;
  feed(g, 1000, 50);
  // A second publisher starting at seq 5 (utime 5 ms), interleaved sample by sample.
  int rejected = 0;
  for (int i = 0; i < 20; ++i) {
    REQUIRE(g.check(1050 + i, 1000 * (1050 + i)) == StreamVerdict::kAccept);
    const StreamVerdict v = g.check(5 + i, 1000 * (5 + i));
    REQUIRE(v == StreamVerdict::kImplausible);  // far behind: never adopted
    ++rejected;
  }
  REQUIRE(g.seq() == 1069);
  // The third message of its progression names it.
  REQUIRE(g.counters().second_stream == rejected - 2);
  REQUIRE(g.last_second().valid);
  REQUIRE(g.last_second().seq == 24);
  REQUIRE(g.last_second().ref_seq == 1069);
  REQUIRE(g.counters().restarts == 0);
}

TEST_CASE("stream guard: a restarted stream (or a junk anchor) re-anchors after three samples",
          "[stream]") {
  StreamGuard g;
  feed(g, 5000, 10);
  // The producer restarts at seq 0: three consistent samples, nothing of the old stream between.
  REQUIRE(g.check(0, 0) == StreamVerdict::kImplausible);
  REQUIRE(g.check(1, 1000) == StreamVerdict::kImplausible);
  REQUIRE(g.check(2, 2000) == StreamVerdict::kRestart);
  REQUIRE(g.seq() == 2);
  REQUIRE(g.check(3, 3000) == StreamVerdict::kAccept);
  REQUIRE(g.counters().restarts == 1);
  // A junk first message (inside the absolute range) is left behind the same way.
  StreamGuard h;
  REQUIRE(h.check(900000000, 900000000000LL) == StreamVerdict::kAccept);
  REQUIRE(h.check(10, 10000) == StreamVerdict::kImplausible);
  REQUIRE(h.check(11, 11000) == StreamVerdict::kImplausible);
  REQUIRE(h.check(12, 12000) == StreamVerdict::kRestart);
  REQUIRE(h.check(13, 13000) == StreamVerdict::kAccept);
  // Absolute range: never adopted, not even as a first message.
  StreamGuard a;
  REQUIRE(a.check(1000000000000000000LL, 8000000000000000000LL) == StreamVerdict::kImplausible);
  REQUIRE(!a.have());
  REQUIRE(a.check(0, 0) == StreamVerdict::kAccept);
}
