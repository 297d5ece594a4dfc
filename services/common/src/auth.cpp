#include "reflex/service/auth.h"

#include <sodium.h>
#include <sys/stat.h>
#include <time.h>

#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "reflex/channels.h"

namespace reflex::service {

namespace {
constexpr std::uint8_t kMagic[4] = {'R', 'X', 'A', '1'};
constexpr const char* kSourceNames[kNumSources] = {"none", "bridge", "estimator", "detector", "safety",
                                                   "operator"};
constexpr std::uint32_t bit(Source s) { return 1u << static_cast<unsigned>(s); }

// Who may publish on each channel is the publisher column of lcmtypes/channels.txt, turned into
// bits by channels.cmake (reflex/channels.h). The compiler checks that table against this file's
// enum: the same source names in the same order, and each entry's bits those of its names.
constexpr bool same(const char* a, const char* b) {
  while (*a != '\0' && *a == *b) ++a, ++b;
  return *a == *b;
}
constexpr bool same_sources() {
  if (channel::kNumSources != kNumSources) return false;
  for (int i = 0; i < kNumSources; ++i)
    if (!same(channel::kSourceNames[i], kSourceNames[i])) return false;
  return true;
}
// "bridge,safety" -> bit(kBridge) | bit(kSafety); bit 0 (none) for a name that is no source.
constexpr std::uint32_t bits_of(const char* list) {
  std::uint32_t bits = 0;
  while (*list != '\0') {
    int n = 0;
    while (list[n] != '\0' && list[n] != ',') ++n;
    int found = 0;
    for (int i = 1; i < kNumSources; ++i) {
      int k = 0;
      while (k < n && kSourceNames[i][k] == list[k]) ++k;
      if (k == n && kSourceNames[i][n] == '\0') found = i;
    }
    bits |= 1u << found;
    list += list[n] == ',' ? n + 1 : n;
  }
  return bits;
}
constexpr bool table_matches_names() {
  for (const auto& e : channel::kAll)
    if (e.sources == 0 || e.sources != bits_of(e.publishers) || (e.sources & 1u)) return false;
  return true;
}
static_assert(same_sources(), "reflex/channels.h: kSourceNames differs from Source (lcmtypes/channels.cmake vs auth.h)");
static_assert(table_matches_names(), "reflex/channels.h: a channel's source bits differ from its publisher names");

void put_u64(std::uint8_t* p, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
std::uint64_t get_u64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
thread_local Source t_source = Source::kNone;

[[noreturn]] void key_error(const std::string& path, int line, const std::string& what) {
  throw std::runtime_error("key file " + path + (line > 0 ? ":" + std::to_string(line) : "") +
                           ": " + what);
}
int hexval(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}
}  // namespace

const char* source_name(Source s) {
  const auto i = static_cast<unsigned>(s);
  return i < kNumSources ? kSourceNames[i] : "unknown";
}

bool source_from_name(const std::string& name, Source* out) {
  for (int i = 1; i < kNumSources; ++i)
    if (name == kSourceNames[i]) {
      *out = static_cast<Source>(i);
      return true;
    }
  return false;
}

std::uint32_t allowed_sources(const std::string& ch) {
  // Start-up only (channel_slot keeps the bits per slot; verify() tests one bit per message).
  for (const auto& e : channel::kAll)
    if (ch == e.channel) return e.sources;
  return 0;
}

std::int64_t wall_us() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

KeyFile load_key_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) key_error(path, 0, "cannot be read (" + std::string(std::strerror(errno)) + ")");
  if (!S_ISREG(st.st_mode)) key_error(path, 0, "is not a regular file");
  if (st.st_mode & 077) {
    char m[8];
    std::snprintf(m, sizeof m, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    key_error(path, 0, std::string("mode ") + m + " lets group or others read or write it: expected 0600 or 0400 (chmod 600)");
  }
  std::ifstream in(path);
  if (!in) key_error(path, 0, "cannot be opened");
  KeyFile k;
  k.path = path;
  std::string line;
  int ln = 0;
  while (std::getline(in, line)) {
    ++ln;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::string name, value, extra;
    if (!(ls >> name)) continue;
    if (!(ls >> value)) key_error(path, ln, "'" + name + "' has no value");
    if (ls >> extra) key_error(path, ln, "unexpected '" + extra + "' after the value of '" + name + "'");
    if (name == "window_ms" || name == "takeover_ms") {
      char* end = nullptr;
      const long long v = std::strtoll(value.c_str(), &end, 10);
      const long long hi = name == "window_ms" ? 600000 : 60000;
      if (*end != '\0' || v < 1 || v > hi)
        key_error(path, ln, name + ": expected an integer in [1, " + std::to_string(hi) + "], got '" + value + "'");
      (name == "window_ms" ? k.window_us : k.takeover_us) = v * 1000;
      continue;
    }
    Source s;
    if (!source_from_name(name, &s))
      key_error(path, ln, "unknown entry '" + name + "': expected bridge, estimator, detector, safety, operator, window_ms or takeover_ms");
    if (value.size() != 2 * kKeyBytes)
      key_error(path, ln, name + ": expected " + std::to_string(2 * kKeyBytes) + " hex digits, got " + std::to_string(value.size()) + " characters");
    const auto i = static_cast<unsigned>(s);
    if (k.have[i]) key_error(path, ln, name + ": key given twice");
    for (std::size_t b = 0; b < kKeyBytes; ++b) {
      const int hi = hexval(value[2 * b]), lo = hexval(value[2 * b + 1]);
      if (hi < 0 || lo < 0) key_error(path, ln, name + ": not a hex digit in the key");
      k.key[i][b] = static_cast<std::uint8_t>(hi * 16 + lo);
    }
    k.have[i] = true;
  }
  return k;
}

const char* Authenticator::verdict_name(int v) {
  static const char* const n[kNumVerdicts] = {"ok", "unauthenticated", "wrong_source", "no_key",
                                              "bad_mac", "stale_time", "replayed", "second_session"};
  return v >= 0 && v < kNumVerdicts ? n[v] : "?";
}

Authenticator::Authenticator(const KeyFile& keys, Source self) : keys_(keys), self_(self) {
  if (sodium_init() < 0) throw std::runtime_error("libsodium could not be initialised");
  if (self != Source::kNone && !keys_.have[static_cast<unsigned>(self)])
    throw std::runtime_error("key file " + keys_.path + ": no key for '" + source_name(self) +
                             "', the source this program signs as");
  for (int i = 1; i < kNumSources; ++i)
    if (keys_.have[static_cast<std::size_t>(i)])
      crypto_generichash_init(&keyed_[static_cast<std::size_t>(i)], keys_.key[static_cast<std::size_t>(i)].data(), kKeyBytes, kMacBytes);
  randombytes_buf(&session_, sizeof session_);
  slots_.reserve(16);
  note_.reserve(256);
}

int Authenticator::channel_slot(const std::string& channel) {
  for (std::size_t i = 0; i < slots_.size(); ++i)
    if (slots_[i].channel == channel) return static_cast<int>(i);
  Slot s;
  s.channel = channel;
  s.allowed = allowed_sources(channel);
  s.takeover_us = channel == service::channel::kReset ? 0 : keys_.takeover_us;
  slots_.push_back(s);
  return static_cast<int>(slots_.size() - 1);
}

void Authenticator::mac(Source src, const char* channel, std::size_t channel_len,
                        const std::uint8_t* msg, std::size_t len, const std::uint8_t* trailer32,
                        std::uint8_t* out) const {
  crypto_generichash_state st = keyed_[static_cast<unsigned>(src)];
  const std::uint8_t zero = 0;
  crypto_generichash_update(&st, reinterpret_cast<const unsigned char*>(channel), channel_len);
  crypto_generichash_update(&st, &zero, 1);
  crypto_generichash_update(&st, msg, len);
  crypto_generichash_update(&st, trailer32, 32);
  crypto_generichash_final(&st, out, kMacBytes);
}

std::size_t Authenticator::sign(const char* channel, std::uint8_t* buf, std::size_t len) {
  std::uint8_t* t = buf + len;
  std::memcpy(t, kMagic, 4);
  t[4] = static_cast<std::uint8_t>(self_);
  t[5] = t[6] = t[7] = 0;
  put_u64(t + 8, session_);
  put_u64(t + 16, ++counter_);
  put_u64(t + 24, static_cast<std::uint64_t>(wall_us()));
  mac(self_, channel, std::strlen(channel), buf, len, t, t + 32);
  return len + kTrailerBytes;
}

std::int64_t Authenticator::rejected() const {
  std::int64_t n = 0;
  for (int v = 1; v < kNumVerdicts; ++v) n += counts_[v];
  return n;
}

int Authenticator::reject(Slot& sl, int verdict, Source src, std::uint64_t session) {
  ++counts_[verdict];
  // The note changes only on a new kind of rejection (no string work per dropped message).
  if (sl.last_reject != verdict || sl.last_reject_src != src) {
    sl.last_reject = verdict;
    sl.last_reject_src = src;
    char buf[200];
    if (verdict == kSecondSession)
      std::snprintf(buf, sizeof buf, "auth: second %s session %016llx on %s dropped", source_name(src),
                    static_cast<unsigned long long>(session), sl.channel.c_str());
    else if (verdict == kWrongSource)
      std::snprintf(buf, sizeof buf, "auth: %s may not publish on %s: dropped", source_name(src),
                    sl.channel.c_str());
    else
      std::snprintf(buf, sizeof buf, "auth: %s message on %s dropped (%s)", verdict == kNoTrailer ? "unauthenticated" : source_name(src),
                    sl.channel.c_str(), verdict_name(verdict));
    note_ = buf;
    ++note_version_;
  }
  return verdict;
}

int Authenticator::verify(int slot, const std::uint8_t* data, std::size_t size,
                          std::int64_t now_mono_us, std::size_t* msg_len, Source* src) {
  Slot& sl = slots_[static_cast<std::size_t>(slot)];
  if (size < kTrailerBytes + 8 || std::memcmp(data + size - kTrailerBytes, kMagic, 4) != 0)
    return reject(sl, kNoTrailer, Source::kNone, 0);
  const std::uint8_t* t = data + size - kTrailerBytes;
  const std::size_t len = size - kTrailerBytes;
  const Source s = t[4] < kNumSources ? static_cast<Source>(t[4]) : Source::kNone;
  if (s == Source::kNone || !(sl.allowed & bit(s))) return reject(sl, kWrongSource, s, 0);
  if (!keys_.have[t[4]]) return reject(sl, kNoKey, s, 0);
  std::uint8_t m[kMacBytes];
  mac(s, sl.channel.data(), sl.channel.size(), data, len, t, m);
  if (crypto_verify_16(m, t + 32) != 0) return reject(sl, kBadMac, s, 0);
  const auto wall = static_cast<std::int64_t>(get_u64(t + 24));
  const std::int64_t dt = wall_us() - wall;
  if (dt > keys_.window_us || dt < -keys_.window_us) return reject(sl, kStaleTime, s, 0);
  const std::uint64_t session = get_u64(t + 8), counter = get_u64(t + 16);
  Stream& st = sl.s[t[4]];
  if (st.have && session == st.session) {
    if (counter <= st.counter) return reject(sl, kReplayed, s, session);
  } else {
    for (int i = 0; i < st.n_retired; ++i)
      if (st.retired[static_cast<std::size_t>(i)] == session) return reject(sl, kReplayed, s, session);
    if (st.have && now_mono_us - st.last_mono_us < sl.takeover_us) {
      st.second_session = session;
      return reject(sl, kSecondSession, s, session);
    }
    if (st.have) {  // the old session fell silent: follow the new one, never the old again
      st.retired[static_cast<std::size_t>(st.next_retired)] = st.session;
      st.next_retired = (st.next_retired + 1) % 8;
      if (st.n_retired < 8) ++st.n_retired;
    }
    st.have = true;
    st.session = session;
  }
  st.counter = counter;
  st.last_mono_us = now_mono_us;
  ++counts_[kOk];
  *msg_len = len;
  *src = s;
  return kOk;
}

Source current_source() { return t_source; }

detail::SourceScope::SourceScope(Source s) : prev(t_source) { t_source = s; }
detail::SourceScope::~SourceScope() { t_source = prev; }

}  // namespace reflex::service
