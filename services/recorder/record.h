// reflex-record's parts that need no socket: LCM udpm datagrams to whole messages (short messages
// and reassembled fragments, byte for byte), the LCM log file format with buffered writes, and the
// udpm URL. Plain C++17 and POSIX; no LCM library (the recorder reads the socket itself, see
// docs/design.md, "Recording").
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace reflex::record {

// LCM's wire format (lcm/udpm_util.h of lcm 1.5): a short message is one datagram
// [magic "LC02"][seqno][channel NUL][payload]; a long one is split into fragments
// [magic "LC03"][seqno][msg_size][fragment_offset][fragment_no u16][n_fragments u16][...]
// with the channel NUL before the payload in fragment 0. All big-endian.
inline constexpr std::uint32_t kMagicShort = 0x4c433032;
inline constexpr std::uint32_t kMagicLong = 0x4c433033;
inline constexpr std::size_t kMaxChannel = 63;            // LCM_MAX_CHANNEL_NAME_LENGTH
// Per reassembled message and in total over the messages in progress (LCM's own store limit).
inline constexpr std::size_t kMaxFragmentedBytes = 1u << 24;  // [bytes] 16 MiB

// One whole LCM message: the channel and the payload exactly as published (the type's encoding
// and anything after it, e.g. an authentication trailer).
struct Message {
  std::string_view channel;
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
  std::int64_t utime = 0;  // [us] receive time (of the last fragment for a fragmented message)
};

struct ParseCounters {
  std::int64_t datagrams = 0;
  std::int64_t short_messages = 0;
  std::int64_t fragments = 0;
  std::int64_t fragmented_messages = 0;   // completed from fragments
  std::int64_t not_lcm = 0;               // no LCM magic, or shorter than a header
  std::int64_t malformed = 0;             // LCM magic but a bad channel, size or offset
  std::int64_t fragments_abandoned = 0;   // incomplete messages given up (replaced or too big)
};

// Datagrams in, whole messages out. A fragmented message is keyed by sender and seqno, as LCM
// does; a few may be in progress at once (interleaved senders). No allocation for short messages;
// fragment buffers are kept and reused.
class Reassembler {
 public:
  static constexpr int kSlots = 8;

  // Returns true when `dgram` completes a message; `out` then points into `dgram` (short) or into
  // the reassembler's buffer (fragmented), valid until the next call.
  bool feed(const std::uint8_t* dgram, std::size_t n, std::uint64_t sender, std::int64_t utime,
            Message& out);
  const ParseCounters& counters() const { return c_; }

 private:
  struct Slot {
    bool used = false;
    std::uint64_t sender = 0;
    std::uint32_t seqno = 0;
    std::uint32_t size = 0;
    std::uint16_t n_fragments = 0;
    std::uint16_t remaining = 0;
    std::uint64_t age = 0;  // feed() count at creation: the oldest is replaced when all are busy
    char channel[kMaxChannel + 1] = {};
    std::vector<std::uint8_t> data;
    std::vector<bool> got;
  };
  bool fragment(const std::uint8_t* d, std::size_t n, std::uint64_t sender, std::int64_t utime,
                Message& out);
  Slot* slot_for(std::uint64_t sender, std::uint32_t seqno, std::uint32_t size,
                 std::uint16_t n_fragments);
  std::size_t bytes_in_progress() const;

  Slot slots_[kSlots];
  Slot done_;  // the last completed fragmented message (out points into it)
  std::uint64_t tick_ = 0;
  ParseCounters c_;
};

// LCM log file (lcm/eventlog.c): per event [sync 0xEDA1DA01][eventnum i64][timestamp i64]
// [channel length i32][data length i32][channel][data], big-endian, eventnum from 0. Events are
// collected in a buffer and written with write(2) when it fills (or on flush()), so a slow disk
// or a blocked write never costs a received datagram: the socket's receive buffer holds them.
class LogWriter {
 public:
  explicit LogWriter(std::size_t buffer_bytes = 1u << 20);
  ~LogWriter();
  LogWriter(const LogWriter&) = delete;
  LogWriter& operator=(const LogWriter&) = delete;

  // Creates (truncates) `path` for writing; false with errno set on failure.
  bool open(const std::string& path);
  bool append(const Message& m);  // false on a write error (errno set)
  bool flush();                   // buffer to the file (write(2))
  bool sync();                    // flush, then fdatasync
  bool close();                   // sync and close
  std::size_t pending() const { return buf_.size(); }
  std::int64_t events() const { return events_; }
  std::int64_t bytes() const { return bytes_; }

 private:
  bool write_all(const std::uint8_t* p, std::size_t n);
  int fd_ = -1;
  std::size_t cap_;
  std::vector<std::uint8_t> buf_;
  std::int64_t events_ = 0;
  std::int64_t bytes_ = 0;
};

// udpm://ADDR:PORT[?key=value&...] (LCM's URL). ttl applies to sending and is accepted;
// recv_buf_size sets the receive buffer. Anything else is an error naming the key.
struct UdpmUrl {
  std::string address;       // dotted IPv4 multicast group
  std::uint16_t port = 0;
  std::int64_t recv_buf_size = 0;  // [bytes] 0: not given
};
// Parses `url`; on failure returns false and a message in `error`.
bool parse_udpm_url(const std::string& url, UdpmUrl& out, std::string& error);

// Per-channel message counts without allocating per message (a linear scan: a run has about ten
// channels).
class ChannelCounts {
 public:
  void add(std::string_view channel);
  const std::vector<std::pair<std::string, std::int64_t>>& all() const { return v_; }

 private:
  std::vector<std::pair<std::string, std::int64_t>> v_;
};

// `s` as a JSON string literal (quotes, backslashes and control characters escaped): the stats
// files of reflex-record and reflex-inproc.
std::string json_str(const std::string& s);

}  // namespace reflex::record
