#include "reflex/service/log_reader.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>

namespace reflex::service {

namespace {

std::uint64_t be(const unsigned char* p, int n) {
  std::uint64_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | p[i];
  return v;
}

// The first bytes of a file for a message: printable ASCII as is, the rest as \xNN.
std::string show(const unsigned char* p, std::size_t n) {
  std::string s = "'";
  for (std::size_t i = 0; i < n; ++i) {
    if (p[i] >= 0x20 && p[i] < 0x7f && p[i] != '\'' && p[i] != '\\') {
      s += static_cast<char>(p[i]);
    } else {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02x", p[i]);
      s += b;
    }
  }
  return s + "'";
}

const unsigned char kSyncBytes[4] = {0xED, 0xA1, 0xDA, 0x01};

}  // namespace

LogReader::LogReader(const std::string& path, bool allow_truncated)
    : path_(path), allow_truncated_(allow_truncated) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) fail("no such file (expected an LCM log file)");
    fail(std::string("cannot read: ") + std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) fail("is a directory, not an LCM log file");
  if (!S_ISREG(st.st_mode)) fail("not a regular file (expected an LCM log file)");
  f_ = std::fopen(path.c_str(), "rb");
  if (!f_) fail(std::string("cannot read: ") + std::strerror(errno));
  size_ = static_cast<std::int64_t>(st.st_size);
  if (size_ == 0) fail("empty file (0 bytes), not an LCM log");
  unsigned char head[16];
  const std::size_t n = std::fread(head, 1, sizeof head, f_);
  const std::size_t k = n < 4 ? n : 4;
  if (std::memcmp(head, kSyncBytes, k) != 0)
    fail("not an LCM log (no event sync word 0xEDA1DA01 at byte 0; starts with " + show(head, n) + ")");
  std::fseek(f_, 0, SEEK_SET);
}

LogReader::~LogReader() {
  if (f_) std::fclose(f_);
}

void LogReader::fail(const std::string& what) const { throw LogError(path_ + ": " + what); }

bool LogReader::sync_follows(std::int64_t from) {
  if (::fseeko(f_, from, SEEK_SET) != 0) return false;
  unsigned char buf[65536];
  std::uint32_t w = 0;
  std::int64_t seen = 0;
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f_)) > 0;) {
    for (std::size_t i = 0; i < n; ++i) {
      w = (w << 8) | buf[i];
      if (++seen >= 4 && w == kSync) return true;
    }
  }
  return false;
}

bool LogReader::next(LogEvent& ev) {
  if (off_ >= size_) return false;
  const std::int64_t rem = size_ - off_;
  const std::string at = std::to_string(off_);
  auto cut = [&](const std::string& why) {
    const std::string msg = "truncated at byte " + at + ": " + why + " (a recording cut short?); " +
                            std::to_string(events_) + " complete events before it";
    if (!allow_truncated_ || events_ == 0) fail(msg);
    truncated_ = path_ + ": " + msg;
    off_ = size_;
    return false;
  };
  unsigned char h[kHeaderBytes];
  const std::size_t got = std::fread(h, 1, rem < kHeaderBytes ? static_cast<std::size_t>(rem) : kHeaderBytes, f_);
  const std::size_t k = got < 4 ? got : 4;
  if (std::memcmp(h, kSyncBytes, k) != 0)
    fail("corrupt at byte " + at + ": " + std::to_string(rem) + " bytes after event " +
         std::to_string(events_ - 1) + " are not an LCM event (no sync word; " +
         show(h, got < 16 ? got : 16) + ")");
  if (rem < kHeaderBytes)
    return cut("an incomplete event header (" + std::to_string(rem) + " of " +
               std::to_string(kHeaderBytes) + " bytes)");
  if (got != static_cast<std::size_t>(kHeaderBytes)) fail("cannot read at byte " + at);
  const auto cl = static_cast<std::int32_t>(be(h + 20, 4));
  const auto dl = static_cast<std::int32_t>(be(h + 24, 4));
  const std::string ev_no = "event " + std::to_string(events_);
  if (cl <= 0 || cl > kMaxChannelLen)
    fail("corrupt at byte " + at + ": " + ev_no + " has channel length " + std::to_string(cl) +
         " (expected 1.." + std::to_string(kMaxChannelLen) + ")");
  if (dl < 0) fail("corrupt at byte " + at + ": " + ev_no + " has data length " + std::to_string(dl));
  const std::int64_t end = off_ + kHeaderBytes + cl + static_cast<std::int64_t>(dl);
  if (end > size_) {
    // the file ends inside this event: a cut recording, unless more events follow (then the
    // length field itself is wrong)
    const std::string claim = ev_no + " claims " + std::to_string(cl) + " + " + std::to_string(dl) + " bytes";
    if (sync_follows(off_ + kHeaderBytes))
      fail("corrupt at byte " + at + ": " + claim + ", beyond the end of the file (" +
           std::to_string(rem - kHeaderBytes) + " left), yet another event follows");
    return cut(claim + ", only " + std::to_string(rem - kHeaderBytes) + " remain");
  }
  ev.eventnum = static_cast<std::int64_t>(be(h + 4, 8));
  ev.timestamp_us = static_cast<std::int64_t>(be(h + 12, 8));
  ev.channel.resize(static_cast<std::size_t>(cl));
  ev.data.resize(static_cast<std::size_t>(dl));
  if (std::fread(&ev.channel[0], 1, ev.channel.size(), f_) != ev.channel.size() ||
      (dl > 0 && std::fread(ev.data.data(), 1, ev.data.size(), f_) != ev.data.size()))
    fail("cannot read " + ev_no + " at byte " + at);
  for (char c : ev.channel)
    if (c < 0x20 || c > 0x7e)
      fail("corrupt at byte " + at + ": " + ev_no + "'s channel name is not text (" +
           show(reinterpret_cast<const unsigned char*>(ev.channel.data()), ev.channel.size()) + ")");
  off_ = end;
  ++events_;
  return true;
}

}  // namespace reflex::service
