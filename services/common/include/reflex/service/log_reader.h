// Reading lcm-logger files without trusting their length fields. lcm's own reader (lcm::LogFile,
// lcm_eventlog_read_next_event) allocates each event's claimed data length + 1 as an int: a claim
// of 0x7fffffff overflows, the allocation fails and fread writes through NULL (SIGSEGV); a cut
// file simply ends early, so a truncated log reads as a shorter good one. Here every length is
// checked against the bytes left in the file before anything is allocated, and a file that is not
// a complete LCM log is refused with LogError naming it, the byte offset and what is wrong (the
// classes and wording of the Python tools' reader, tools/reflex_tools/logread.py).
// Offline use only (tools, calibration): exceptions and allocation are fine here.
#pragma once

#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

namespace reflex::service {

class LogError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct LogEvent {
  std::int64_t eventnum = 0;
  std::int64_t timestamp_us = 0;  // [us] lcm-logger's receive time
  std::string channel;
  std::vector<std::uint8_t> data;
};

class LogReader {
 public:
  static constexpr std::uint32_t kSync = 0xEDA1DA01u;
  static constexpr int kHeaderBytes = 28;      // sync, eventnum, timestamp, channel and data length
  static constexpr int kMaxChannelLen = 999;   // lcm's own reader refuses longer names too

  // Opens `path`. LogError if it is missing, not a regular file, empty or does not start with an
  // LCM event. allow_truncated: an incomplete last event ends the log (truncated() says so)
  // instead of being an error.
  explicit LogReader(const std::string& path, bool allow_truncated = false);
  ~LogReader();
  LogReader(const LogReader&) = delete;
  LogReader& operator=(const LogReader&) = delete;

  // The next event into ev (its buffers are reused); false at the end of the file. LogError on a
  // corrupt event, or a truncated one unless allowed.
  bool next(LogEvent& ev);

  const std::string& path() const { return path_; }
  std::int64_t size() const { return size_; }
  std::int64_t events() const { return events_; }       // complete events read so far
  const std::string& truncated() const { return truncated_; }  // "" or what was dropped

 private:
  [[noreturn]] void fail(const std::string& what) const;
  bool sync_follows(std::int64_t from);  // another event's sync word after byte `from`?

  std::string path_;
  bool allow_truncated_ = false;
  std::FILE* f_ = nullptr;
  std::int64_t size_ = 0;
  std::int64_t off_ = 0;
  std::int64_t events_ = 0;
  std::string truncated_;
};

}  // namespace reflex::service
