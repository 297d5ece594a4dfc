#include "reflex/core/stream_guard.h"

#include <cstdio>

namespace reflex::core {

const char* stream_verdict_name(StreamVerdict v) {
  switch (v) {
    case StreamVerdict::kAccept: return "accepted";
    case StreamVerdict::kDuplicate: return "duplicate";
    case StreamVerdict::kOutOfOrder: return "out of order";
    case StreamVerdict::kImplausible: return "implausible";
    case StreamVerdict::kRestart: return "restart";
  }
  return "?";
}

StreamGuard::StreamGuard(const StreamWindow& w) : w_(w) {
  if (w_.max_seq_jump < 1) w_.max_seq_jump = 1;
  if (w_.max_utime_jump_us < 1) w_.max_utime_jump_us = 1;
}

void StreamGuard::reset() {
  have_ = false;
  chain_have_ = false;
  chain_len_ = 0;
  chain_interleaved_ = false;
  accepted_since_chain_ = false;
}

StreamVerdict StreamGuard::check(std::int64_t seq, std::int64_t utime) {
  const bool in_range = seq >= 0 && utime >= 0 && seq <= kMaxPlausible && utime <= kMaxPlausible;
  StreamVerdict v = StreamVerdict::kImplausible;
  if (in_range && !have_) {
    have_ = true;
    seq_ = seq;
    utime_ = utime;
    ++n_.accepted;
    return StreamVerdict::kAccept;
  }
  if (in_range) {
    // Both in [0, 1e17]: the differences cannot overflow.
    const std::int64_t ds = seq - seq_, du = utime - utime_;
    if (ds == 0 && du == 0) {
      ++n_.duplicates;
      return StreamVerdict::kDuplicate;
    }
    const bool far = ds > w_.max_seq_jump || ds < -w_.max_seq_jump || du > w_.max_utime_jump_us ||
                     du < -w_.max_utime_jump_us;
    if (!far && ds > 0 && du > 0) {
      seq_ = seq;
      utime_ = utime;
      accepted_since_chain_ = true;
      ++n_.accepted;
      return StreamVerdict::kAccept;
    }
    v = (!far && ds <= 0 && du <= 0) ? StreamVerdict::kOutOfOrder : StreamVerdict::kImplausible;
  }
  if (v == StreamVerdict::kOutOfOrder)
    ++n_.out_of_order;
  else
    ++n_.implausible;
  last_rej_.valid = true;
  last_rej_.verdict = v;
  last_rej_.seq = seq;
  last_rej_.utime_us = utime;
  last_rej_.ref_seq = seq_;
  last_rej_.ref_utime_us = utime_;
  if (!in_range) return v;  // never part of a progression

  // Does it continue the chain of rejected messages?
  const bool follows = chain_have_ && seq > chain_seq_ && seq - chain_seq_ <= w_.max_seq_jump &&
                       utime > chain_utime_ && utime - chain_utime_ <= w_.max_utime_jump_us;
  if (follows) {
    ++chain_len_;
    if (accepted_since_chain_) chain_interleaved_ = true;
  } else {
    chain_have_ = true;
    chain_len_ = 1;
    chain_interleaved_ = false;
  }
  chain_seq_ = seq;
  chain_utime_ = utime;
  accepted_since_chain_ = false;
  if (chain_interleaved_ && chain_len_ >= kSecondAfter) {
    ++n_.second_stream;
    last_second_ = last_rej_;
  } else if (!chain_interleaved_ && chain_len_ >= kRestartAfter) {
    seq_ = seq;
    utime_ = utime;
    ++n_.restarts;
    chain_have_ = false;
    chain_len_ = 0;
    return StreamVerdict::kRestart;
  }
  return v;
}

int StreamGuard::describe(char* buf, std::size_t n, const char* stream) const {
  if (n == 0) return 0;
  const auto ll = [](std::int64_t v) { return static_cast<long long>(v); };
  int len = std::snprintf(buf, n, "%s: %lld implausible, %lld out of order, %lld duplicates, %lld restarts",
                          stream, ll(n_.implausible), ll(n_.out_of_order), ll(n_.duplicates),
                          ll(n_.restarts));
  auto more = [&](const char* fmt, auto... args) {
    if (len < 0 || static_cast<std::size_t>(len) >= n) return;
    len += std::snprintf(buf + len, n - static_cast<std::size_t>(len), fmt, args...);
  };
  if (last_rej_.valid)
    more("; newest rejected (%s): seq %lld utime %lld us, stream at seq %lld utime %lld us",
         stream_verdict_name(last_rej_.verdict), ll(last_rej_.seq), ll(last_rej_.utime_us),
         ll(last_rej_.ref_seq), ll(last_rej_.ref_utime_us));
  if (last_second_.valid)
    more("; second stream (%lld messages): seq %lld utime %lld us beside seq %lld utime %lld us",
         ll(n_.second_stream), ll(last_second_.seq), ll(last_second_.utime_us),
         ll(last_second_.ref_seq), ll(last_second_.ref_utime_us));
  if (len < 0) {
    buf[0] = '\0';
    return 0;
  }
  return static_cast<std::size_t>(len) >= n ? static_cast<int>(n - 1) : len;
}

}  // namespace reflex::core
