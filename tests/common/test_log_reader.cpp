// service::LogReader: the events of a valid log exactly as lcm::LogFile reads them, and every kind
// of bad file (missing, directory, empty, text, cut, lying lengths, garbage) refused with the
// file, the byte offset and what is wrong, without allocating a claimed length.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "reflex/service/log_reader.h"

using reflex::service::LogError;
using reflex::service::LogEvent;
using reflex::service::LogReader;

namespace {

std::string tmp(const std::string& name) {
  return "/tmp/reflex_test_log_" + std::to_string(::getpid()) + "_" + name;
}

std::string bytes_of(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

void write(const std::string& p, const std::string& b) { std::ofstream(p, std::ios::binary) << b; }

// A valid log of n events on two channels, written by lcm's own writer.
std::string valid_log(int n) {
  const std::string p = tmp("valid.lcmlog");
  lcm::LogFile lf(p, "w");
  for (int k = 0; k < n; ++k) {
    std::string data(static_cast<std::size_t>(10 + k % 7), static_cast<char>('a' + k % 26));
    lcm::LogEvent ev;
    ev.eventnum = k;
    ev.timestamp = 1000 * k;
    ev.channel = k % 2 ? "REFLEX_JOINTS" : "REFLEX_WRENCH";
    ev.datalen = static_cast<int32_t>(data.size());
    ev.data = &data[0];
    REQUIRE(lf.writeEvent(&ev) == 0);
  }
  return p;
}

// One event header with arbitrary (lying) lengths, then the given channel and data bytes.
std::string event(const std::string& ch, const std::string& data, int32_t chlen, int32_t datalen) {
  std::string h;
  auto put = [&h](uint64_t v, int n) {
    for (int i = n - 1; i >= 0; --i) h += static_cast<char>((v >> (8 * i)) & 0xff);
  };
  put(LogReader::kSync, 4);
  put(0, 8);
  put(0, 8);
  put(static_cast<uint32_t>(chlen), 4);
  put(static_cast<uint32_t>(datalen), 4);
  return h + ch + data;
}

// The error reading all of `p`, "" if none.
std::string error_of(const std::string& p, bool allow_truncated = false) {
  try {
    LogReader r(p, allow_truncated);
    LogEvent ev;
    while (r.next(ev)) {
    }
  } catch (const LogError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("log reader: a valid log reads exactly as lcm::LogFile reads it", "[log]") {
  const std::string p = valid_log(50);
  lcm::LogFile lf(p, "r");
  LogReader r(p);
  LogEvent ev;
  int n = 0;
  for (const lcm::LogEvent* e = lf.readNextEvent(); e; e = lf.readNextEvent(), ++n) {
    REQUIRE(r.next(ev));
    CHECK(ev.eventnum == e->eventnum);
    CHECK(ev.timestamp_us == e->timestamp);
    CHECK(ev.channel == e->channel);
    CHECK(std::string(ev.data.begin(), ev.data.end()) ==
          std::string(static_cast<const char*>(e->data), static_cast<std::size_t>(e->datalen)));
  }
  CHECK(n == 50);
  CHECK_FALSE(r.next(ev));
  CHECK(r.events() == 50);
  CHECK(r.truncated().empty());
  std::remove(p.c_str());
}

TEST_CASE("log reader: bad files are refused with the file, the offset and what is wrong", "[log]") {
  const std::string good = valid_log(20);
  const std::string g = bytes_of(good);
  const std::string p = tmp("bad.lcmlog");
  CHECK(error_of(p + ".missing") == p + ".missing: no such file (expected an LCM log file)");
  CHECK(error_of("/tmp") == "/tmp: is a directory, not an LCM log file");
  write(p, "");
  CHECK(error_of(p) == p + ": empty file (0 bytes), not an LCM log");
  write(p, "# a text file\n");
  CHECK(error_of(p) == p + ": not an LCM log (no event sync word 0xEDA1DA01 at byte 0; starts with "
                           "'# a text file\\x0a')");
  // the last event (REFLEX_JOINTS, 10 + 19 % 7 = 15 data bytes) cut 5 bytes into its data
  const std::size_t last = g.size() - (28 + 13 + 15);
  write(p, g.substr(0, last + 28 + 13 + 5));
  CHECK(error_of(p) == p + ": truncated at byte " + std::to_string(last) + ": event 19 claims 13 + 15 "
                           "bytes, only 18 remain (a recording cut short?); 19 complete events before it");
  {  // allowed: the 19 complete events, and what was dropped
    LogReader r(p, true);
    LogEvent ev;
    int n = 0;
    while (r.next(ev)) ++n;
    CHECK(n == 19);
    CHECK(r.truncated().find("truncated at byte " + std::to_string(last)) != std::string::npos);
  }
  write(p, g.substr(0, last + 10));
  CHECK(error_of(p).find("an incomplete event header (10 of 28 bytes)") != std::string::npos);
  // an event claiming 2 GB at the end: truncated; at the start with events after it: corrupt
  write(p, g + event("REFLEX_WRENCH", std::string(100, '\x01'), 13, 0x7fffffff));
  CHECK(error_of(p).find("truncated at byte " + std::to_string(g.size()) +
                         ": event 20 claims 13 + 2147483647 bytes, only 113 remain") != std::string::npos);
  write(p, event("REFLEX_WRENCH", std::string(100, '\x01'), 13, 0x7ffffff0) + g);
  CHECK(error_of(p, true) == p + ": corrupt at byte 0: event 0 claims 13 + 2147483632 bytes, beyond the "
                                 "end of the file (" + std::to_string(g.size() + 113) +
                                 " left), yet another event follows");
  write(p, g + event("X", "", -5, 0));
  CHECK(error_of(p).find("corrupt at byte " + std::to_string(g.size()) +
                         ": event 20 has channel length -5") != std::string::npos);
  write(p, g + event("X", "", 1, -1) + "X");
  CHECK(error_of(p).find("has data length -1") != std::string::npos);
  write(p, g + event("\x01\x02", "", 2, 0));
  CHECK(error_of(p).find("channel name is not text") != std::string::npos);
  write(p, g + "garbage after the log");
  CHECK(error_of(p, true).find("corrupt at byte " + std::to_string(g.size()) + ": 21 bytes after event 19 "
                               "are not an LCM event") != std::string::npos);
  std::remove(p.c_str());
  std::remove(good.c_str());
}
