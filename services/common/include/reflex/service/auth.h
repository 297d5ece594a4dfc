// Message authentication for the pipeline's LCM channels (docs/security.md).
//
// Every message a service publishes carries a 48-byte trailer after its LCM encoding. LCM's
// decoders (C++, Python, Java) stop at the end of the message's own fields, so lcm-spy,
// lcm-logger, lcm-logplayer and the log readers see the same fields as before; the trailer is
// recorded verbatim with the datagram.
//
//   offset  size  field
//        0     4  magic "RXA1"
//        4     1  source (Source below)
//        5     3  zero
//        8     8  session: random per publishing process start, little-endian
//       16     8  counter: +1 per message of the session, little-endian
//       24     8  wall_us: CLOCK_REALTIME at signing [us], little-endian
//       32    16  mac: keyed BLAKE2b-128 (libsodium crypto_generichash) with the source's key over
//                 channel name, one zero byte, the LCM-encoded message, trailer bytes 0..31
//
// A receiver accepts a message on a channel only from the channel's sources (allowed_sources),
// with a valid MAC under that source's key, a wall time within the window of its own clock, and
// a counter above the last one of the session it follows. A second session of the same source
// (a second publisher with the same key, or a replayed recording) is dropped and named in the
// receiver's status until the current session has been silent for takeover_us (REFLEX_RESET:
// each reset is a new one-shot session, followed at once; a retired session never again).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <sodium.h>

namespace reflex::service {

enum class Source : std::uint8_t {
  kNone = 0,
  kBridge = 1,
  kEstimator = 2,
  kDetector = 3,
  kSafety = 4,
  kOperator = 5,
};
inline constexpr int kNumSources = 6;
const char* source_name(Source s);
// False if `name` is none of bridge, estimator, detector, safety, operator.
bool source_from_name(const std::string& name, Source* out);

// Bit (1 << Source) per source allowed to publish on `channel`: its publisher column in
// lcmtypes/channels.txt (reflex/channels.h, kAll). 0 for a channel outside the list (its messages
// are dropped by an authenticating receiver). A look-up in the table: called once per channel_slot.
std::uint32_t allowed_sources(const std::string& channel);

inline constexpr std::size_t kTrailerBytes = 48;
inline constexpr std::size_t kKeyBytes = 32;
inline constexpr std::size_t kMacBytes = 16;
using Key = std::array<std::uint8_t, kKeyBytes>;

// A deployment key file (made by `reflex keys`):
//   # comment
//   bridge    <64 hex digits>
//   ...       (any of bridge, estimator, detector, safety, operator)
//   window_ms 2000      optional: accepted |receiver clock - wall_us| [ms], 1..600000
//   takeover_ms 500     optional: silence after which a new session of a source is followed, 1..60000
struct KeyFile {
  std::string path;
  std::array<Key, kNumSources> key{};
  std::array<bool, kNumSources> have{};
  std::int64_t window_us = 2000000;
  std::int64_t takeover_us = 500000;
};
// Reads and checks a key file. Throws std::runtime_error naming the file, the line and what is
// wrong; refuses a file that group or others may read or write (mode must be 0600 or 0400).
KeyFile load_key_file(const std::string& path);

class Authenticator {
 public:
  enum Verdict : int {
    kOk = 0,
    kNoTrailer,      // too short or no magic: unauthenticated or foreign
    kWrongSource,    // a source that may not publish on this channel
    kNoKey,          // the source's key is not in this process's key file
    kBadMac,         // forged or corrupted
    kStaleTime,      // wall time outside the window: an old recording replayed, or a bad clock
    kReplayed,       // counter not above the session's last, or a retired session
    kSecondSession,  // another session of the source while the current one is alive
    kNumVerdicts
  };
  static const char* verdict_name(int v);

  // self: the source this process signs as (its key must be in the file). Throws otherwise.
  Authenticator(const KeyFile& keys, Source self);

  Source self() const { return self_; }
  // Registers a channel for verification (start-up only; allocates). Returns its slot.
  int channel_slot(const std::string& channel);
  // Appends the trailer after buf[0, len); buf must have room for len + kTrailerBytes. Returns
  // the signed length. No allocation.
  std::size_t sign(const char* channel, std::uint8_t* buf, std::size_t len);
  // Checks a datagram received on the channel of `slot`. On kOk, *msg_len is the length of the
  // LCM message (without the trailer) and *src its source. Counts every verdict. No allocation.
  int verify(int slot, const std::uint8_t* data, std::size_t size, std::int64_t now_mono_us,
             std::size_t* msg_len, Source* src);

  std::int64_t count(int verdict) const { return counts_[verdict]; }
  std::int64_t rejected() const;
  // "" or a one-line note on what was rejected most recently and which second source/session
  // was seen: for the service's status detail. Changes only when a new kind of rejection is seen.
  const std::string& note() const { return note_; }
  // Bumped whenever note() changes.
  std::uint64_t note_version() const { return note_version_; }

 private:
  struct Stream {  // one (channel, source) pair
    bool have = false;
    std::uint64_t session = 0, counter = 0;
    std::int64_t last_mono_us = 0;
    std::array<std::uint64_t, 8> retired{};
    int n_retired = 0, next_retired = 0;
    std::uint64_t second_session = 0;
  };
  struct Slot {
    std::string channel;
    std::uint32_t allowed = 0;
    // [us] silence before a new session is followed: the key file's takeover for streams, 0 for
    // REFLEX_RESET (every reset is its own short-lived operator session).
    std::int64_t takeover_us = 0;
    std::array<Stream, kNumSources> s{};
    int last_reject = -1;  // verdict of the last rejection noted
    Source last_reject_src = Source::kNone;
  };
  int reject(Slot& sl, int verdict, Source src, std::uint64_t session);
  void mac(Source src, const char* channel, std::size_t channel_len, const std::uint8_t* msg,
           std::size_t len, const std::uint8_t* trailer32, std::uint8_t* out) const;

  KeyFile keys_;
  // Per source, the hash state after absorbing the key block: copied per message instead of
  // keying afresh (saves one of the 2-5 BLAKE2b compressions of a pipeline message).
  std::array<crypto_generichash_state, kNumSources> keyed_{};
  Source self_;
  std::uint64_t session_ = 0;
  std::uint64_t counter_ = 0;
  std::vector<Slot> slots_;
  std::array<std::int64_t, kNumVerdicts> counts_{};
  std::string note_;
  std::uint64_t note_version_ = 0;
};

// [us] CLOCK_REALTIME.
std::int64_t wall_us();

// The source of the message being dispatched on this thread (kNone outside an authenticated
// handler, or when the instance does not authenticate).
Source current_source();

namespace detail {
// Set by the authenticating subscription trampoline around the handler call.
struct SourceScope {
  explicit SourceScope(Source s);
  ~SourceScope();
  Source prev;
};
}  // namespace detail

}  // namespace reflex::service
