// bench-fuzz: the generated LCM decoders (mended at build time, lcmtypes/mend_lcm_decoders.cmake)
// and the checked log reader (services/common/log_reader) fed mutated input, built with
// AddressSanitizer + UndefinedBehaviorSanitizer (this target only): any out-of-bounds read,
// overflow or escaping exception ends the run with a report and a non-zero exit status.
//
//   bench-fuzz [--per-type N] [--log-files N] [--seed S] [--type NAME]
//
// 1. Crafted: each string length of each type's valid encodings set to 0, -1, INT32_MIN and one
//    past the buffer, each array count to -1 and its minimum: decode() must return -1.
// 2. Messages: N mutated messages per type from valid encodings (random bytes and bit flips,
//    length and count fields set to 0, -1, 0x80000000, huge, truncation, extension, splices).
//    A decode that succeeds must account for every byte it consumed (getEncodedSize() == return).
// 3. Logs: mutated LCM log files (event headers, sync words, channel / data lengths, truncation,
//    garbage) through service::LogReader (strict or --allow-truncated), each event's payload
//    decoded as its channel's type. A log with intact framing reads completely; one cut inside an
//    event is refused at that event's byte (or, allowed, ends there).
// The seed is printed; the same seed repeats the same inputs. `make test` runs a short pass,
// `bench-fuzz` alone the long one (>= 1e6 messages per type) and prints messages/s.
#include <sanitizer/common_interface_defs.h>
#include <unistd.h>

#include <chrono>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "lcm_layout.h"
#include "reflex/service/cli.h"
#include "reflex/service/log_reader.h"

using namespace reflex;
using lcm_layout::LengthField;
using Bytes = std::vector<std::uint8_t>;
using Rng = std::mt19937_64;

namespace {

// What is being decoded right now: printed if a sanitizer ends the run, to reproduce it.
struct Current {
  const char* what = "";
  std::uint64_t seed = 0;
  long long iteration = -1;
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
} g_cur;

void print_current() {
  std::fprintf(stderr, "bench-fuzz: fault while decoding %s, seed %llu, iteration %lld, %zu bytes:",
               g_cur.what, static_cast<unsigned long long>(g_cur.seed), g_cur.iteration, g_cur.size);
  for (std::size_t i = 0; i < g_cur.size && i < 4096; ++i)
    std::fprintf(stderr, "%s%02x", i % 32 ? "" : "\n  ", g_cur.data[i]);
  std::fprintf(stderr, "\n");
}

[[noreturn]] void fail(const std::string& why) {
  std::fprintf(stderr, "bench-fuzz: FAILED: %s\n", why.c_str());
  print_current();
  std::exit(1);
}

// Decodes data[0..n) from an exactly sized heap copy (ASan sees a read one byte past the end).
template <class T>
int decode_exact(const std::uint8_t* data, std::size_t n, T& m) {
  std::unique_ptr<std::uint8_t[]> copy(new std::uint8_t[n ? n : 1]);
  if (n) std::memcpy(copy.get(), data, n);
  g_cur.data = copy.get();
  g_cur.size = n;
  int r = 0;
  try {
    r = m.decode(copy.get(), 0, static_cast<int>(n));
  } catch (const std::exception& e) {
    fail(std::string("decode() threw ") + e.what());
  }
  if (r >= 0) {
    if (r < 8 || static_cast<std::size_t>(r) > n) fail("decode() returned " + std::to_string(r));
    if (m.getEncodedSize() != r)
      fail("decoded message re-encodes to " + std::to_string(m.getEncodedSize()) +
           " bytes, decode() consumed " + std::to_string(r));
    Bytes back(static_cast<std::size_t>(r));
    if (m.encode(back.data(), 0, r) < 0) fail("a decoded message does not encode");
  }
  g_cur.data = nullptr;  // the copy goes now
  g_cur.size = 0;
  return r;
}

// ---- valid messages ----------------------------------------------------------------------------

std::string rand_string(Rng& rng, int max_len) {
  std::string s(std::uniform_int_distribution<int>(0, max_len)(rng), ' ');
  for (char& c : s) c = static_cast<char>(std::uniform_int_distribution<int>(32, 126)(rng));
  return s;
}
double rd(Rng& rng) { return std::uniform_real_distribution<double>(-1e3, 1e3)(rng); }
std::int64_t ri(Rng& rng) { return static_cast<std::int64_t>(rng() >> 1); }
void fill(Rng& rng, double* v, int n) { for (int i = 0; i < n; ++i) v[i] = rd(rng); }

template <class T> T make(Rng& rng);

template <> joints_t make(Rng& rng) {
  joints_t m{};
  m.utime = ri(rng); m.seq = ri(rng); m.publish_mono_us = ri(rng);
  fill(rng, m.q_a_rad, 3); fill(rng, m.qd_a_radps, 3); fill(rng, m.tau_m_Nm, 3);
  return m;
}
template <> imu_t make(Rng& rng) {
  imu_t m{};
  m.utime = ri(rng); m.seq = ri(rng); m.publish_mono_us = ri(rng);
  fill(rng, m.f_S_mps2, 3); fill(rng, m.omega_S_radps, 3);
  return m;
}
template <> state_t make(Rng& rng) {
  state_t m{};
  m.utime = ri(rng); m.seq = ri(rng); m.answers_seq = ri(rng); m.imu_seq = ri(rng);
  fill(rng, m.x_E, 3); fill(rng, m.xd_E, 3); fill(rng, m.xdd_ekf, 3); fill(rng, m.xdd_numeric, 3);
  fill(rng, m.tau_m_Nm, 3);
  m.filter_kind = static_cast<std::int8_t>(rng() % 2);
  static const int dims[] = {0, 9, 15};
  m.n_states = static_cast<std::int8_t>(dims[rng() % 3]);
  m.p_diag.resize(static_cast<std::size_t>(m.n_states));
  for (double& d : m.p_diag) d = rd(rng);
  m.fk_status = static_cast<std::int8_t>(rng() % 3); m.observable = rng() & 1;
  m.obs_min_sv = rd(rng); m.imu_fresh = rng() & 1; m.flags = static_cast<std::int32_t>(rng() % 8);
  return m;
}
template <> wrench_entry_t make(Rng& rng) {
  wrench_entry_t m{};
  m.method = rand_string(rng, 24);
  fill(rng, m.wrench, 3); fill(rng, m.threshold, 3);
  for (auto& e : m.exceeded) e = rng() & 1;
  return m;
}
template <> wrench_t make(Rng& rng) {
  wrench_t m{};
  m.utime = ri(rng); m.seq = ri(rng); m.answers_seq = ri(rng); m.publish_mono_us = ri(rng);
  m.n_methods = static_cast<std::int16_t>(rng() % 6);
  for (int i = 0; i < m.n_methods; ++i) m.methods.push_back(make<wrench_entry_t>(rng));
  m.primary = static_cast<std::int16_t>(static_cast<int>(rng() % 8) - 1);
  m.state_flags = static_cast<std::int32_t>(rng() % 8);
  return m;
}
template <> contact_t make(Rng& rng) {
  contact_t m{};
  m.utime = ri(rng); m.seq = ri(rng); m.answers_seq = ri(rng); m.publish_mono_us = ri(rng);
  m.method = rand_string(rng, 24); m.primary = rng() & 1; m.axis = static_cast<std::int8_t>(rng() % 3);
  fill(rng, m.wrench, 3); fill(rng, m.threshold, 3); fill(rng, m.xd_E, 3);
  m.body = rand_string(rng, 16); m.body_confidence = rd(rng);
  m.contact_class = rand_string(rng, 12); m.class_confidence = rd(rng);
  return m;
}
template <> safety_cmd_t make(Rng& rng) {
  safety_cmd_t m{};
  m.utime = ri(rng); m.seq = ri(rng); m.answers_seq = ri(rng); m.publish_mono_us = ri(rng);
  m.mode = static_cast<std::int8_t>(rng() % 5); m.reason = rand_string(rng, 40);
  fill(rng, m.direction, 3); fill(rng, m.distance, 3); m.latched = rng() & 1;
  return m;
}
template <> reset_t make(Rng& rng) {
  reset_t m{};
  m.utime = ri(rng); m.seq = ri(rng); m.publish_mono_us = ri(rng);
  m.operator_name = rand_string(rng, 16); m.reason = rand_string(rng, 40);
  return m;
}
template <> status_t make(Rng& rng) {
  status_t m{};
  m.utime = ri(rng); m.seq = ri(rng); m.publish_mono_us = ri(rng);
  m.service = rand_string(rng, 12); m.state = static_cast<std::int8_t>(rng() % 5);
  m.detail = rand_string(rng, 60);
  m.n_counters = static_cast<std::int16_t>(rng() % 9);
  for (int i = 0; i < m.n_counters; ++i) {
    m.counter_names.push_back(rand_string(rng, 20));
    m.counter_values.push_back(ri(rng));
  }
  m.cycle_time_us_last = rd(rng); m.cycle_time_us_max = rd(rng); m.overruns = ri(rng);
  return m;
}
template <> truth_t make(Rng& rng) {
  truth_t m{};
  m.utime = ri(rng); m.seq = ri(rng); m.publish_mono_us = ri(rng);
  fill(rng, m.x_E, 3); fill(rng, m.xd_E, 3); fill(rng, m.xdd_E, 3); fill(rng, m.q_a_rad, 3);
  fill(rng, m.tau_m_Nm, 3); fill(rng, m.wrench_ext_x, 3); m.contact_force_n = rd(rng);
  m.n_bodies = static_cast<std::int16_t>(rng() % 4);
  for (int i = 0; i < m.n_bodies; ++i) m.bodies.push_back(rand_string(rng, 14));
  m.loop_closure_err_m = rd(rng);
  return m;
}

struct Seed {
  Bytes enc;
  std::vector<LengthField> fields;  // string lengths and array counts
};

template <class T>
std::vector<Seed> seeds(Rng& rng, const char* name, int n) {
  std::vector<Seed> out;
  for (int i = 0; i < n; ++i) {
    Seed s;
    s.enc = lcm_layout::encode(make<T>(rng));
    bool ok = false;
    s.fields = lcm_layout::length_fields<T>(s.enc, ok);
    if (s.enc.empty() || !ok)
      fail(std::string(name) + ": a valid encoding does not match tests/lcmtypes/lcm_layout.h");
    out.push_back(std::move(s));
  }
  return out;
}

// ---- mutations ---------------------------------------------------------------------------------

std::int64_t special_length(Rng& rng, int width, std::int64_t left) {
  if (width == 4) {
    const std::int64_t v[] = {0, 1, -1, INT32_MIN, INT32_MIN + 1, INT32_MAX, left, left + 1,
                              left - 1, 0x10000, static_cast<std::int32_t>(rng())};
    return v[rng() % (sizeof v / sizeof v[0])];
  }
  if (width == 2) {
    const std::int64_t v[] = {0, 1, -1, INT16_MIN, INT16_MAX, left, left + 1, static_cast<std::int16_t>(rng())};
    return v[rng() % (sizeof v / sizeof v[0])];
  }
  const std::int64_t v[] = {0, 1, -1, INT8_MIN, INT8_MAX, static_cast<std::int8_t>(rng())};
  return v[rng() % (sizeof v / sizeof v[0])];
}

std::size_t pick(Rng& rng, std::size_t n) { return n ? rng() % n : 0; }

// One mutation of `b`; `fields` are the length fields of the valid encoding it came from.
// Returns true if it only appended bytes (the message must still decode).
bool mutate(Rng& rng, Bytes& b, const std::vector<LengthField>& fields, const Bytes& other) {
  const std::size_t body = 8;  // mostly keep the fingerprint: otherwise decode stops at once
  switch (rng() % 10) {
    case 0: case 1: case 2: {  // a string length or array count to a special value
      if (fields.empty() || b.empty()) break;
      const LengthField& f = fields[pick(rng, fields.size())];
      if (f.offset + f.width > b.size()) break;
      const auto left = static_cast<std::int64_t>(b.size() - f.offset - f.width);
      lcm_layout::write_be(b.data() + f.offset, f.width, special_length(rng, f.width, left));
      break;
    }
    case 3: {  // random bytes
      const int k = 1 + static_cast<int>(rng() % 4);
      for (int i = 0; i < k && !b.empty(); ++i) {
        const std::size_t at = rng() % 16 && b.size() > body ? body + pick(rng, b.size() - body)
                                                             : pick(rng, b.size());
        b[at] = static_cast<std::uint8_t>(rng());
      }
      break;
    }
    case 4:  // a bit flip
      if (!b.empty()) b[pick(rng, b.size())] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
      break;
    case 5:  // truncate
      b.resize(pick(rng, b.size()));
      break;
    case 6: {  // extend: trailing bytes are ignored by decoders (the auth trailer relies on it)
      const int k = 1 + static_cast<int>(rng() % 48);
      for (int i = 0; i < k; ++i) b.push_back(static_cast<std::uint8_t>(rng()));
      return true;
    }
    case 7: {  // a special int32 anywhere after the fingerprint
      if (b.size() < body + 4) break;
      const std::size_t at = body + pick(rng, b.size() - body - 3);
      lcm_layout::write_be(b.data() + at, 4, special_length(rng, 4, static_cast<std::int64_t>(b.size() - at - 4)));
      break;
    }
    case 8: {  // splice: a slice of another valid encoding over this one
      if (other.empty() || b.size() <= body) break;
      const std::size_t from = pick(rng, other.size()), len = 1 + pick(rng, std::min<std::size_t>(64, other.size() - from));
      const std::size_t at = body + pick(rng, b.size() - body);
      for (std::size_t i = 0; i < len && at + i < b.size(); ++i) b[at + i] = other[from + i];
      break;
    }
    default: {  // remove or duplicate a chunk (shifts every later field)
      if (b.size() <= body) break;
      const std::size_t at = body + pick(rng, b.size() - body), len = 1 + pick(rng, std::min<std::size_t>(16, b.size() - at));
      if (rng() & 1) b.erase(b.begin() + static_cast<long>(at), b.begin() + static_cast<long>(at + len));
      else {
        const Bytes chunk(b.begin() + static_cast<long>(at), b.begin() + static_cast<long>(at + len));
        b.insert(b.begin() + static_cast<long>(at), chunk.begin(), chunk.end());
      }
      break;
    }
  }
  return false;
}

// ---- phases ------------------------------------------------------------------------------------

struct Counts {
  long long decoded = 0, accepted = 0, rejected = 0;
};

template <class T>
void crafted(const char* name, const std::vector<Seed>& ss, Counts& c) {
  g_cur.what = name;
  g_cur.iteration = -1;
  for (const Seed& s : ss)
    for (const LengthField& f : s.fields) {
      const auto left = static_cast<std::int64_t>(s.enc.size() - f.offset - f.width);
      std::vector<std::int64_t> bad;
      if (f.width == 4) bad = {INT32_MIN, INT32_MIN + 1, 0, -1, left + 1};  // the reported crash first
      else bad = {-1, f.width == 2 ? INT16_MIN : INT8_MIN};
      for (std::int64_t v : bad) {
        Bytes b = s.enc;
        lcm_layout::write_be(b.data() + f.offset, f.width, v);
        T m;
        const int r = decode_exact(b.data(), b.size(), m);
        ++c.decoded;
        ++c.rejected;
        if (r != -1)
          fail(std::string(name) + ": " + (f.width == 4 ? "string length " : "array count ") +
               std::to_string(v) + " at byte " + std::to_string(f.offset) + " decoded to " +
               std::to_string(r) + " instead of -1");
      }
    }
}

template <class T>
Counts fuzz_type(const char* name, std::uint64_t seed, long long per_type) {
  Rng rng(seed ^ std::hash<std::string>{}(name));
  g_cur.what = name;
  g_cur.seed = seed;
  const std::vector<Seed> ss = seeds<T>(rng, name, 16);
  Counts c;
  crafted<T>(name, ss, c);
  for (long long it = 0; it < per_type; ++it) {
    g_cur.iteration = it;
    const Seed& s = ss[pick(rng, ss.size())];
    Bytes b = s.enc;
    const int n_ops = 1 + static_cast<int>(rng() % 3);
    bool only_extended = true;
    for (int k = 0; k < n_ops; ++k)
      only_extended = mutate(rng, b, s.fields, ss[pick(rng, ss.size())].enc) && only_extended;
    T m;
    const int r = decode_exact(b.data(), b.size(), m);
    ++c.decoded;
    if (r >= 0) ++c.accepted; else ++c.rejected;
    if (only_extended && r != static_cast<int>(s.enc.size()))
      fail(std::string(name) + ": a valid message with trailing bytes decoded to " + std::to_string(r));
  }
  return c;
}

// Decoders by channel, as the log readers use them.
struct Channel {
  const char* name;
  std::function<Bytes(Rng&)> make;
  std::function<int(const std::uint8_t*, std::size_t)> decode;
};

template <class T>
Channel channel(const char* name) {
  return {name, [](Rng& rng) { return lcm_layout::encode(make<T>(rng)); },
          [](const std::uint8_t* p, std::size_t n) { T m; return decode_exact(p, n, m); }};
}

struct LogCounts {
  long long files = 0, events = 0, refused = 0, cut_allowed = 0, payloads_accepted = 0,
            payloads_rejected = 0;
};

LogCounts fuzz_logs(std::uint64_t seed, long long n_files) {
  const std::vector<Channel> chans = {
      channel<joints_t>("REFLEX_JOINTS"),   channel<imu_t>("REFLEX_IMU"),
      channel<state_t>("REFLEX_STATE"),     channel<wrench_t>("REFLEX_WRENCH"),
      channel<contact_t>("REFLEX_CONTACT"), channel<safety_cmd_t>("REFLEX_SAFETY"),
      channel<truth_t>("REFLEX_TRUTH"),     channel<status_t>("REFLEX_STATUS"),
      channel<reset_t>("REFLEX_RESET")};
  Rng rng(seed ^ 0x6c6f67ull);
  LogCounts c;
  // LogReader reads files: one, rewritten each time, in memory if possible (rewriting a file on
  // ext4 flushes it to disk: 5x slower).
  char shm[] = "/dev/shm/reflex-bench-fuzz-XXXXXX", tmp[] = "/tmp/reflex-bench-fuzz-XXXXXX";
  const char* d = ::mkdtemp(shm);
  if (!d) d = ::mkdtemp(tmp);
  if (!d) fail("cannot create a temporary directory under /dev/shm or /tmp");
  const std::string dir = d, path = dir + "/fuzz.lcmlog";
  for (long long it = 0; it < n_files; ++it) {
    // A valid log: 4..40 events on the pipeline's channels (and now and then a foreign one).
    std::string log;
    std::vector<std::size_t> starts;
    const int n_ev = 4 + static_cast<int>(rng() % 37);
    for (int e = 0; e < n_ev; ++e) {
      starts.push_back(log.size());
      const Channel& ch = chans[pick(rng, chans.size())];
      const Bytes data = rng() % 20 ? ch.make(rng) : Bytes(pick(rng, 64), 0xAB);
      lcm_layout::append_log_event(log, e, ri(rng), rng() % 30 ? ch.name : "FOREIGN_CHANNEL",
                                data.data(), data.size());
    }
    // Mutate: one kind per file, so the clean and truncated cases have known answers.
    const int kind = static_cast<int>(rng() % 8);
    const std::size_t victim = pick(rng, starts.size());
    const std::size_t at = starts[victim];
    std::size_t cut = log.size();
    switch (kind) {
      case 0: break;  // clean
      case 1: cut = at + 1 + pick(rng, (victim + 1 < starts.size() ? starts[victim + 1] : log.size()) - at - 1);
              log.resize(cut); break;  // truncated inside event `victim`
      case 2: lcm_layout::write_be(reinterpret_cast<std::uint8_t*>(&log[at]), 4, static_cast<std::int64_t>(rng())); break;  // sync
      case 3: lcm_layout::write_be(reinterpret_cast<std::uint8_t*>(&log[at + 20]), 4, special_length(rng, 4, static_cast<std::int64_t>(log.size() - at - 28))); break;
      case 4: lcm_layout::write_be(reinterpret_cast<std::uint8_t*>(&log[at + 24]), 4, special_length(rng, 4, static_cast<std::int64_t>(log.size() - at - 28))); break;
      case 5: for (int k = 0; k < 1 + static_cast<int>(rng() % 8); ++k) log[pick(rng, log.size())] = static_cast<char>(rng()); break;
      case 6: { const int k = 1 + static_cast<int>(rng() % 40); for (int i = 0; i < k; ++i) log.push_back(static_cast<char>(rng())); break; }
      default: {  // one event's payload mutated as a message (lengths inside it); log framing intact
        std::size_t pos = at + 28;
        const auto clen = static_cast<std::size_t>(lcm_layout::read_be(reinterpret_cast<const std::uint8_t*>(&log[at + 20]), 4));
        const auto dlen = static_cast<std::size_t>(lcm_layout::read_be(reinterpret_cast<const std::uint8_t*>(&log[at + 24]), 4));
        pos += clen;
        if (dlen < 12) break;  // mutate after the fingerprint: random bytes, a special int32
        for (int i = 0; i < 3; ++i) log[pos + 8 + pick(rng, dlen - 8)] = static_cast<char>(rng());
        if (rng() & 1) {
          const std::size_t at4 = pos + 8 + pick(rng, dlen - 11);
          lcm_layout::write_be(reinterpret_cast<std::uint8_t*>(&log[at4]), 4,
                               special_length(rng, 4, static_cast<std::int64_t>(pos + dlen - at4 - 4)));
        }
        break;
      }
    }
    g_cur.what = "log file";
    g_cur.seed = seed;
    g_cur.iteration = it;
    std::ofstream(path, std::ios::binary | std::ios::trunc) << log;
    const bool allow_truncated = rng() & 1;
    std::int64_t n_read = 0;
    std::string why, truncated;
    try {
      service::LogReader reader(path, allow_truncated);
      service::LogEvent ev;
      while (reader.next(ev)) {
        ++n_read;
        for (const Channel& ch : chans)
          if (ev.channel == ch.name) {
            if (ch.decode(ev.data.data(), ev.data.size()) >= 0) ++c.payloads_accepted;
            else ++c.payloads_rejected;
          }
      }
      truncated = reader.truncated();
    } catch (const service::LogError& e) {
      why = e.what();
      if (why.find(path) == std::string::npos || why.find("byte") == std::string::npos)
        fail("a log error does not name the file and byte offset: " + why);
    }
    const bool refused = !why.empty();
    ++c.files;
    c.events += n_read;
    if (refused) ++c.refused;
    if (!truncated.empty()) ++c.cut_allowed;
    const std::string at_byte = "at byte " + std::to_string(at) + ":";
    if ((kind == 0 || kind == 7) && (refused || !truncated.empty() || n_read != n_ev))
      fail("a log with intact framing was not read completely (" + std::to_string(n_read) +
           " of " + std::to_string(n_ev) + " events): " + why);
    if (kind == 1) {
      // cut inside event `victim`: refused there, or (allowed, after >= 1 complete event) ended there
      const bool ended = allow_truncated && victim > 0;
      const std::string& text = ended ? truncated : why;
      if (n_read != static_cast<std::int64_t>(victim) || refused == ended ||
          text.find("truncated " + at_byte) == std::string::npos)
        fail("a log cut at byte " + std::to_string(cut) + " inside the event at byte " +
             std::to_string(at) + " (" + std::to_string(victim) + " events before it, " +
             (allow_truncated ? "allowed" : "strict") + ") was read as " + std::to_string(n_read) +
             " events: " + why + truncated);
    }
  }
  std::remove(path.c_str());
  ::rmdir(dir.c_str());
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  long long per_type = 1000000, log_files = 65000, seed_arg = 19;  // 65000 files: >= 1e6 events
  std::string only;
  reflex::cli::Parser("bench-fuzz",
                      "Fuzzes every LCM type's generated decoder and the checked log reader under ASan + UBSan:\n"
                      "mutated messages per type and mutated log files; a fault stops it with the input that\n"
                      "caused it. Prints decoded / accepted / rejected counts and the rate. No network.")
      .integer("per-type", "N", "mutated messages per type (default 1000000)", &per_type, 0, 1000000000000LL)
      .integer("log-files", "N", "mutated log files (default 65000)", &log_files, 0, 1000000000000LL)
      .integer("seed", "S", "seed of the mutations (default 19)", &seed_arg, 0, 9223372036854775807LL)
      .text("type", "NAME", "only this type (e.g. status_t; 'none': the log files only; default: all)", &only)
      .parse_or_exit(argc, argv);
  const auto seed = static_cast<std::uint64_t>(seed_arg);
  __sanitizer_set_death_callback(print_current);
  std::printf("bench-fuzz: seed %llu, %lld mutated messages per type, %lld mutated log files "
              "(ASan + UBSan)\n", static_cast<unsigned long long>(seed), per_type, log_files);
  std::printf("%-16s %10s %10s %10s %12s\n", "type", "decoded", "accepted", "rejected", "msgs/s");
  std::fflush(stdout);
  using Clock = std::chrono::steady_clock;
  long long total = 0;
  double total_s = 0.0;
  auto run = [&](const char* name, auto fn) {
    if (!only.empty() && only != name) return;
    const auto t0 = Clock::now();
    const Counts c = fn(name, seed, per_type);
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    total += c.decoded;
    total_s += s;
    std::printf("%-16s %10lld %10lld %10lld %12.0f\n", name, c.decoded, c.accepted, c.rejected,
                c.decoded / s);
    std::fflush(stdout);
  };
  run("joints_t", fuzz_type<joints_t>);
  run("imu_t", fuzz_type<imu_t>);
  run("state_t", fuzz_type<state_t>);
  run("wrench_entry_t", fuzz_type<wrench_entry_t>);
  run("wrench_t", fuzz_type<wrench_t>);
  run("contact_t", fuzz_type<contact_t>);
  run("safety_cmd_t", fuzz_type<safety_cmd_t>);
  run("reset_t", fuzz_type<reset_t>);
  run("status_t", fuzz_type<status_t>);
  run("truth_t", fuzz_type<truth_t>);
  if (total > 0)
    std::printf("messages: %lld decoded in %.2f s, %.0f msgs/s, no fault\n", total, total_s,
                total / total_s);
  const auto t0 = Clock::now();
  const LogCounts lc = fuzz_logs(seed, log_files);
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("logs: %lld files (%lld refused with file and offset, %lld cut and read up to the "
              "cut with --allow-truncated), %lld events read, payloads %lld accepted / %lld "
              "rejected, %.0f events/s, no fault\n",
              lc.files, lc.refused, lc.cut_allowed, lc.events, lc.payloads_accepted,
              lc.payloads_rejected, lc.events / s);
  return 0;
}
