// reflex-record's parts: datagrams to whole messages (LCM's wire format), the log writer read back
// with LCM's own reader, the udpm URL.
#include <catch2/catch.hpp>
#include <lcm/eventlog.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "record.h"

using namespace reflex::record;

namespace {

using Bytes = std::vector<std::uint8_t>;

void put32(Bytes& b, std::uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) b.push_back(static_cast<std::uint8_t>(v >> s));
}
void put16(Bytes& b, std::uint16_t v) {
  b.push_back(static_cast<std::uint8_t>(v >> 8));
  b.push_back(static_cast<std::uint8_t>(v));
}

Bytes payload(std::size_t n, std::uint8_t seed) {
  Bytes p(n);
  for (std::size_t i = 0; i < n; ++i) p[i] = static_cast<std::uint8_t>(seed + i * 7 + (i >> 8));
  return p;
}

Bytes short_dgram(const std::string& ch, const Bytes& data, std::uint32_t seqno = 1) {
  Bytes b;
  put32(b, kMagicShort);
  put32(b, seqno);
  b.insert(b.end(), ch.begin(), ch.end());
  b.push_back(0);
  b.insert(b.end(), data.begin(), data.end());
  return b;
}

// LCM's fragmentation (lcm_udpm.c publish): fragment 0 carries the channel, then payload bytes;
// the others payload only; fragment_offset counts payload bytes.
std::vector<Bytes> fragments(const std::string& ch, const Bytes& data, std::uint32_t seqno,
                             std::size_t per_fragment) {
  std::vector<Bytes> out;
  const std::size_t first = per_fragment - ch.size() - 1;
  const std::size_t n = 1 + (data.size() > first ? (data.size() - first + per_fragment - 1) / per_fragment : 0);
  std::size_t off = 0;
  for (std::size_t k = 0; k < n; ++k) {
    Bytes b;
    put32(b, kMagicLong);
    put32(b, seqno);
    put32(b, static_cast<std::uint32_t>(data.size()));
    put32(b, static_cast<std::uint32_t>(off));
    put16(b, static_cast<std::uint16_t>(k));
    put16(b, static_cast<std::uint16_t>(n));
    std::size_t take = k == 0 ? first : per_fragment;
    if (take > data.size() - off) take = data.size() - off;
    if (k == 0) {
      b.insert(b.end(), ch.begin(), ch.end());
      b.push_back(0);
    }
    b.insert(b.end(), data.begin() + static_cast<long>(off), data.begin() + static_cast<long>(off + take));
    off += take;
    out.push_back(b);
  }
  return out;
}

bool feed(Reassembler& r, const Bytes& d, Message& m, std::uint64_t sender = 1, std::int64_t t = 5) {
  return r.feed(d.data(), d.size(), sender, t, m);
}

Bytes as_bytes(const Message& m) { return Bytes(m.data, m.data + m.size); }

}  // namespace

TEST_CASE("a short message comes out byte for byte, trailing bytes included") {
  Reassembler r;
  Bytes data = payload(300, 3);
  const Bytes trailer = {0xA5, 0x01, 0x02, 0x03, 0xFF, 0x00, 0x7E};  // e.g. an authentication trailer
  data.insert(data.end(), trailer.begin(), trailer.end());
  const Bytes d = short_dgram("REFLEX_JOINTS", data);
  Message m;
  REQUIRE(feed(r, d, m, 1, 1234));
  CHECK(m.channel == "REFLEX_JOINTS");
  CHECK(as_bytes(m) == data);
  CHECK(m.utime == 1234);
  CHECK(r.counters().short_messages == 1);
  // empty payload and a 63-character channel are valid LCM
  const std::string ch63(63, 'C');
  const Bytes d63 = short_dgram(ch63, {});  // m points into the datagram: keep it
  REQUIRE(feed(r, d63, m));
  CHECK(m.channel == ch63);
  CHECK(m.size == 0);
}

TEST_CASE("datagrams that are not LCM, or bad LCM, are counted and give nothing") {
  Reassembler r;
  Message m;
  CHECK_FALSE(feed(r, Bytes{1, 2, 3}, m));                               // shorter than a header
  CHECK_FALSE(feed(r, Bytes{'X', 'Y', 'Z', 'W', 0, 0, 0, 1, 'A', 0}, m));  // foreign magic
  CHECK(r.counters().not_lcm == 2);
  Bytes nonul;
  put32(nonul, kMagicShort);
  put32(nonul, 1);
  for (int i = 0; i < 80; ++i) nonul.push_back('A');  // no NUL within 64 bytes
  CHECK_FALSE(feed(r, nonul, m));
  CHECK_FALSE(feed(r, short_dgram(std::string(64, 'C'), {1}), m));  // channel too long
  Bytes lhdr;
  put32(lhdr, kMagicLong);
  put32(lhdr, 1);
  CHECK_FALSE(feed(r, lhdr, m));  // fragment header cut short
  CHECK(r.counters().malformed == 3);
  CHECK(r.counters().datagrams == 5);
}

TEST_CASE("fragments are reassembled in any order, repeats ignored") {
  Reassembler r;
  const Bytes data = payload(5000, 11);
  auto fr = fragments("REFLEX_BIG", data, 42, 1400);
  REQUIRE(fr.size() == 4);
  Message m;
  CHECK_FALSE(feed(r, fr[2], m));
  CHECK_FALSE(feed(r, fr[2], m));  // repeated fragment
  CHECK_FALSE(feed(r, fr[0], m));
  CHECK_FALSE(feed(r, fr[3], m));
  REQUIRE(feed(r, fr[1], m, 1, 99));
  CHECK(m.channel == "REFLEX_BIG");
  CHECK(as_bytes(m) == data);
  CHECK(m.utime == 99);
  CHECK(r.counters().fragmented_messages == 1);
  CHECK(r.counters().fragments == 5);
}

TEST_CASE("interleaved fragmented messages of two senders both complete") {
  Reassembler r;
  const Bytes a = payload(3000, 1), b = payload(4000, 2);
  auto fa = fragments("A", a, 7, 1000), fb = fragments("B", b, 7, 1000);  // same seqno, other sender
  Message m;
  std::vector<std::pair<std::string, Bytes>> got;
  const std::size_t n = std::max(fa.size(), fb.size());
  for (std::size_t k = 0; k < n; ++k) {
    if (k < fa.size() && feed(r, fa[k], m, 10)) got.emplace_back(std::string(m.channel), as_bytes(m));
    if (k < fb.size() && feed(r, fb[k], m, 20)) got.emplace_back(std::string(m.channel), as_bytes(m));
  }
  REQUIRE(got.size() == 2);
  CHECK(got[0] == std::make_pair(std::string("A"), a));
  CHECK(got[1] == std::make_pair(std::string("B"), b));
}

TEST_CASE("an incomplete fragmented message is given up, not mixed into the next one") {
  Reassembler r;
  Message m;
  auto f1 = fragments("X", payload(3000, 5), 1, 1000);
  CHECK_FALSE(feed(r, f1[0], m));  // fragments 1.. lost
  // the sender's counter wrapped onto the same seqno with another size: the old one is dropped
  const Bytes d2 = payload(2500, 6);
  auto f2 = fragments("X", d2, 1, 1000);
  bool done = false;
  for (auto& f : f2) done = feed(r, f, m) || done;
  REQUIRE(done);
  CHECK(as_bytes(m) == d2);
  CHECK(r.counters().fragments_abandoned == 1);
  // more unfinished messages than slots: the oldest are given up, the newest still completes
  for (std::uint32_t s = 100; s < 100 + Reassembler::kSlots + 3; ++s)
    CHECK_FALSE(feed(r, fragments("Y", payload(3000, 1), s, 1000)[0], m));
  const Bytes d3 = payload(3000, 9);
  auto f3 = fragments("Z", d3, 500, 1000);
  done = false;
  for (auto& f : f3) done = feed(r, f, m) || done;
  REQUIRE(done);
  CHECK(as_bytes(m) == d3);
  CHECK(r.counters().fragments_abandoned == 1 + 4);
}

TEST_CASE("fragments claiming bytes beyond their message are rejected") {
  Reassembler r;
  Message m;
  auto fr = fragments("X", payload(3000, 5), 3, 1000);
  Bytes bad = fr[1];
  bad[12] = 0;  // fragment_offset := 0x00......+ big: beyond the message
  bad[13] = 0;
  bad[14] = 0x0B;
  bad[15] = 0xB8;  // 3000: the payload would end past the message size
  CHECK_FALSE(feed(r, bad, m));
  Bytes huge = fr[0];
  huge[8] = 0x7F;  // msg_size far beyond the 16 MiB limit
  CHECK_FALSE(feed(r, huge, m));
  Bytes zero = fr[0];
  zero[18] = zero[19] = 0;  // zero fragments
  CHECK_FALSE(feed(r, zero, m));
  CHECK(r.counters().malformed == 3);
}

TEST_CASE("the log writer's file is read back by LCM's own reader, event for event") {
  char path[] = "/tmp/reflex_record_testXXXXXX";
  const int tfd = mkstemp(path);
  REQUIRE(tfd >= 0);
  close(tfd);
  std::vector<std::pair<std::string, Bytes>> sent;
  {
    LogWriter w(4096);  // small buffer: several flushes, and one event larger than the buffer
    REQUIRE(w.open(path));
    for (int i = 0; i < 200; ++i) {
      const std::string ch = i % 3 ? "REFLEX_JOINTS" : "REFLEX_STATUS";
      Bytes d = payload(static_cast<std::size_t>(20 + i * 3), static_cast<std::uint8_t>(i));
      if (i == 100) d = payload(20000, 1);
      Message m{ch, d.data(), d.size(), 1700000000000000LL + i};
      REQUIRE(w.append(m));
      sent.emplace_back(ch, d);
    }
    CHECK(w.events() == 200);
    REQUIRE(w.close());
  }
  lcm_eventlog_t* l = lcm_eventlog_create(path, "r");
  REQUIRE(l);
  std::size_t k = 0;
  for (lcm_eventlog_event_t* e = lcm_eventlog_read_next_event(l); e;
       e = lcm_eventlog_read_next_event(l), ++k) {
    REQUIRE(k < sent.size());
    CHECK(e->eventnum == static_cast<std::int64_t>(k));
    CHECK(e->timestamp == 1700000000000000LL + static_cast<std::int64_t>(k));
    CHECK(std::string(e->channel, static_cast<std::size_t>(e->channellen)) == sent[k].first);
    const auto* p = static_cast<const std::uint8_t*>(e->data);
    CHECK(Bytes(p, p + e->datalen) == sent[k].second);
    lcm_eventlog_free_event(e);
  }
  lcm_eventlog_destroy(l);
  CHECK(k == sent.size());
  std::remove(path);
}

TEST_CASE("udpm URLs: the recorder's options, and clear errors") {
  UdpmUrl u;
  std::string err;
  REQUIRE(parse_udpm_url("udpm://239.255.76.67:7667?ttl=0&recv_buf_size=16777216", u, err));
  CHECK(u.address == "239.255.76.67");
  CHECK(u.port == 7667);
  CHECK(u.recv_buf_size == 16777216);
  REQUIRE(parse_udpm_url("udpm://239.1.2.3:1", u, err));
  CHECK(u.recv_buf_size == 0);
  // each refused URL and what its message names
  const std::pair<const char*, const char*> bad[] = {
      {"memq://", "not a udpm URL"},
      {"udpm://10.0.0.1:7667", "not multicast"},
      {"udpm://239.255.76.67:0", "port '0'"},
      {"udpm://239.255.76.67:7667?ttl=300", "ttl"},
      {"udpm://239.255.76.67:7667?recv_buf_size=big", "recv_buf_size 'big'"},
      {"udpm://239.255.76.67:7667?bogus=1", "unknown option 'bogus'"},
  };
  for (const auto& [url, named] : bad) {
    INFO(url);
    CHECK_FALSE(parse_udpm_url(url, u, err));
    CHECK(err.find(named) != std::string::npos);
  }
}

TEST_CASE("json_str: quotes, backslashes and control characters escaped (the stats files)") {
  CHECK(json_str("REFLEX_JOINTS") == "\"REFLEX_JOINTS\"");
  CHECK(json_str("a\"b\\c") == "\"a\\\"b\\\\c\"");
  CHECK(json_str(std::string("x\ny\t") + '\x01') == "\"x\\u000ay\\u0009\\u0001\"");
  CHECK(json_str("") == "\"\"");
}

TEST_CASE("mutated datagrams: every message given out lies inside what was fed, sizes agree") {
  // Short and fragmented messages with random bytes changed, cut or extended (run under ASan
  // this also checks no read outside the datagram).
  std::mt19937 rng(19);
  Reassembler r;
  std::vector<Bytes> seeds = {short_dgram("REFLEX_JOINTS", payload(200, 1))};
  for (auto& f : fragments("REFLEX_BIG", payload(5000, 2), 9, 1400)) seeds.push_back(f);
  std::int64_t out_msgs = 0;
  for (int i = 0; i < 200000; ++i) {
    Bytes d = seeds[rng() % seeds.size()];
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      switch (rng() % 3) {
        case 0:
          if (!d.empty()) d[rng() % d.size()] = static_cast<std::uint8_t>(rng());
          break;
        case 1:
          d.resize(rng() % (d.size() + 1));
          break;
        default:
          d.resize(d.size() + rng() % 64, static_cast<std::uint8_t>(rng()));
      }
    }
    Message m;
    if (!r.feed(d.data(), d.size(), rng() % 3, i, m)) continue;
    ++out_msgs;
    REQUIRE(m.channel.size() <= kMaxChannel);
    REQUIRE(m.size <= kMaxFragmentedBytes);
    const bool in_dgram = m.data >= d.data() && m.data + m.size <= d.data() + d.size();
    if (!in_dgram) REQUIRE(m.size > 0);  // reassembled: in the reassembler's own buffer
  }
  const ParseCounters& c = r.counters();
  CHECK(c.datagrams == 200000);
  CHECK(out_msgs == c.short_messages + c.fragmented_messages);
  // each datagram is a short message, a fragment, not LCM or a malformed short message
  CHECK(c.short_messages + c.fragments + c.not_lcm <= c.datagrams);
  CHECK(c.datagrams <= c.short_messages + c.fragments + c.not_lcm + c.malformed);
  CHECK(c.fragmented_messages > 0);
  CHECK(c.malformed > 0);
}

TEST_CASE("channel counts") {
  ChannelCounts c;
  for (int i = 0; i < 5; ++i) c.add("A");
  c.add("B");
  REQUIRE(c.all().size() == 2);
  CHECK(c.all()[0] == std::make_pair(std::string("A"), std::int64_t{5}));
  CHECK(c.all()[1].second == 1);
}
