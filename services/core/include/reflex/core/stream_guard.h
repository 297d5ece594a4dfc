// Plausibility of one message stream's (seq, utime) progression (joints, IMU, state, wrench: a
// producer whose seq and utime both increase with every message).
//
// check() compares a message with the newest accepted one of the stream:
//   kAccept       seq and utime both ahead, within the window: the stream moves to it;
//   kDuplicate    the same seq and utime again (a duplicated datagram): counted, not a fault;
//   kOutOfOrder   seq and utime both behind, within the window (an old message): dropped;
//   kImplausible  outside the window (far ahead or far behind), seq and utime disagreeing (one
//                 ahead, the other not), or outside the absolute range (negative, or beyond
//                 kMaxPlausible): dropped;
//   kRestart      see below: the stream re-anchored on this message.
// A rejected message never moves the stream, so one junk message (utime 8e18, seq 1e18 with a
// valid fingerprint) costs exactly itself: the next valid sample is accepted.
//
// Rejected messages that progress among themselves (each ahead of the previous rejected one,
// within the window) are a second progression on the channel:
//   - interleaved with accepted messages: a second stream (another publisher on the channel);
//     second_stream_seen() counts its messages, last_second() names it;
//   - kRestartAfter of them in a row with nothing accepted in between: the producer restarted
//     (or the stream's anchor was junk). The guard re-anchors on the newest and returns kRestart;
//     the caller re-initialises what depended on the old stream.
// No allocation; describe() formats into a caller's buffer.
#pragma once

#include <cstddef>
#include <cstdint>

#include "reflex/core/fields.h"

namespace reflex::core {

struct StreamWindow {
  std::int64_t max_seq_jump = 1000;          // [messages] |seq - newest seq| beyond: implausible, >= 1
  std::int64_t max_utime_jump_us = 1000000;  // [us] |utime - newest utime| beyond: implausible, >= 1
};
// The keys of a `window:` block (fields.h).
template <class V>
void visit_fields(V& v, StreamWindow& c) {
  v.field("max_seq_jump", c.max_seq_jump,
          {"samples", fields::closed(1, 1e9), "a seq further ahead / behind than this is rejected, never adopted"});
  v.field("max_utime_jump_us", c.max_utime_jump_us,
          {"us", fields::closed(1, 1e12), "the same for utime"});
}

enum class StreamVerdict : int { kAccept = 0, kDuplicate, kOutOfOrder, kImplausible, kRestart };
const char* stream_verdict_name(StreamVerdict v);

class StreamGuard {
 public:
  // seq and utime above this are never plausible (1e17: 3000 years of microseconds, so an epoch
  // utime passes and 8e18 does not).
  static constexpr std::int64_t kMaxPlausible = 100000000000000000LL;
  // Rejected messages progressing among themselves, in a row, before the guard re-anchors
  // (nothing accepted between them) or names a second stream (accepted ones between them).
  static constexpr int kRestartAfter = 3;
  static constexpr int kSecondAfter = 3;

  explicit StreamGuard(const StreamWindow& w = {});

  StreamVerdict check(std::int64_t seq, std::int64_t utime_us);
  // True for kAccept and kRestart (the caller processes the message).
  static bool passes(StreamVerdict v) { return v == StreamVerdict::kAccept || v == StreamVerdict::kRestart; }
  void reset();  // forget the stream (not the counters)

  bool have() const { return have_; }
  std::int64_t seq() const { return seq_; }          // newest accepted
  std::int64_t utime_us() const { return utime_; }

  struct Counters {
    std::int64_t accepted = 0, duplicates = 0, out_of_order = 0, implausible = 0, restarts = 0;
    std::int64_t second_stream = 0;  // rejected messages attributed to a second stream
  };
  const Counters& counters() const { return n_; }
  std::int64_t rejected() const { return n_.duplicates + n_.out_of_order + n_.implausible; }

  // The newest rejected message (not duplicates) and the stream's newest at that moment.
  struct Rejection {
    bool valid = false;
    StreamVerdict verdict = StreamVerdict::kAccept;
    std::int64_t seq = 0, utime_us = 0;          // the rejected message
    std::int64_t ref_seq = 0, ref_utime_us = 0;  // the stream's newest accepted then
  };
  const Rejection& last_rejection() const { return last_rej_; }
  // The newest message attributed to a second stream (valid once one has been seen).
  const Rejection& last_second() const { return last_second_; }

  // "<stream>: 2 implausible (newest seq 1000000000000000000 utime 8000000000000000000 us vs
  // stream seq 1203 utime 1203000 us), 1 duplicate, ..." into buf (always terminated); returns
  // the length written.
  int describe(char* buf, std::size_t n, const char* stream) const;

 private:
  StreamWindow w_;
  bool have_ = false;
  std::int64_t seq_ = 0, utime_ = 0;
  // Chain of rejected messages progressing among themselves.
  bool chain_have_ = false;
  std::int64_t chain_seq_ = 0, chain_utime_ = 0;
  int chain_len_ = 0;
  bool chain_interleaved_ = false;  // accepted messages came between chain members
  bool accepted_since_chain_ = false;
  Counters n_;
  Rejection last_rej_, last_second_;
};

}  // namespace reflex::core
