// Field layout of the reflex LCM types' encodings, written from lcmtypes/*.lcm: where each string
// length and array count sits in an encoded message, so the fuzz test and the crafted-length
// tests can aim at them. walk() must consume a valid encoding exactly: a .lcm change this file
// misses fails the tests that use it. Also a writer of log events for building test logs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "reflex/contact_t.hpp"
#include "reflex/imu_t.hpp"
#include "reflex/joints_t.hpp"
#include "reflex/reset_t.hpp"
#include "reflex/safety_cmd_t.hpp"
#include "reflex/state_t.hpp"
#include "reflex/status_t.hpp"
#include "reflex/truth_t.hpp"
#include "reflex/wrench_entry_t.hpp"
#include "reflex/wrench_t.hpp"

namespace reflex::lcm_layout {

// One field per token, in .lcm order: b int8/boolean, h int16, i int32, q int64/double,
// s string, e wrench_entry_t; B / H an int8 / int16 array count. Suffix: a number for a
// fixed-size array, N for an array of the last count.
template <class T> const char* layout();
template <> inline const char* layout<joints_t>() { return "q q q q3 q3 q3"; }
template <> inline const char* layout<imu_t>() { return "q q q q3 q3"; }
template <> inline const char* layout<state_t>() { return "q q q q q q3 q3 q3 q3 q3 b B qN b b q b i"; }
template <> inline const char* layout<wrench_entry_t>() { return "s q3 q3 b3"; }
template <> inline const char* layout<wrench_t>() { return "q q q q H eN h i"; }
template <> inline const char* layout<contact_t>() { return "q q q q s b b q3 q3 q3 s q s q"; }
template <> inline const char* layout<safety_cmd_t>() { return "q q q q b s q3 q3 b"; }
template <> inline const char* layout<reset_t>() { return "q q q s s"; }
template <> inline const char* layout<status_t>() { return "q q q s b s H sN qN q q q"; }
template <> inline const char* layout<truth_t>() { return "q q q q3 q3 q3 q3 q3 q3 q q H sN q"; }

struct LengthField {
  std::size_t offset;  // [byte] in the encoding (fingerprint included)
  int width;           // 4: a string length (counts the NUL); 2 / 1: an int16 / int8 array count
};

inline std::int64_t read_be(const std::uint8_t* p, int width) {
  std::uint64_t v = 0;
  for (int i = 0; i < width; ++i) v = (v << 8) | p[i];
  if (width < 8 && (v >> (8 * width - 1)) & 1u) v |= ~std::uint64_t{0} << (8 * width);  // sign
  return static_cast<std::int64_t>(v);
}

inline void write_be(std::uint8_t* p, int width, std::int64_t value) {
  const auto v = static_cast<std::uint64_t>(value);
  for (int i = 0; i < width; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * (width - 1 - i)));
}

// Walks `layout` over p[pos..n), appending the length fields; false if the bytes do not fit.
inline bool walk(const char* layout, const std::uint8_t* p, std::size_t n, std::size_t& pos,
                 std::vector<LengthField>& fields) {
  std::int64_t count = 0;
  for (const char* t = layout; *t;) {
    if (*t == ' ') { ++t; continue; }
    const char kind = *t++;
    std::int64_t reps = 1;
    if (*t == 'N') { reps = count; ++t; }
    else if (*t >= '0' && *t <= '9') { reps = 0; while (*t >= '0' && *t <= '9') reps = 10 * reps + (*t++ - '0'); }
    for (std::int64_t r = 0; r < reps; ++r) {
      int w = 0;
      switch (kind) {
        case 'b': w = 1; break;
        case 'h': w = 2; break;
        case 'i': w = 4; break;
        case 'q': w = 8; break;
        case 'B': case 'H': {
          w = kind == 'B' ? 1 : 2;
          if (n - pos < static_cast<std::size_t>(w)) return false;
          fields.push_back({pos, w});
          count = read_be(p + pos, w);
          if (count < 0) return false;
          break;
        }
        case 's': {
          if (n - pos < 4) return false;
          const std::int64_t len = read_be(p + pos, 4);
          if (len < 1 || static_cast<std::size_t>(len) > n - pos - 4) return false;
          fields.push_back({pos, 4});
          pos += 4 + static_cast<std::size_t>(len);
          continue;
        }
        case 'e':
          if (!walk(lcm_layout::layout<wrench_entry_t>(), p, n, pos, fields)) return false;
          continue;
        default: return false;
      }
      if (n - pos < static_cast<std::size_t>(w)) return false;
      pos += static_cast<std::size_t>(w);
    }
  }
  return true;
}

// The length fields of a valid encoding of T; empty `ok` if the layout does not match exactly.
template <class T>
std::vector<LengthField> length_fields(const std::vector<std::uint8_t>& enc, bool& ok) {
  std::vector<LengthField> f;
  std::size_t pos = 8;  // after the fingerprint
  ok = enc.size() >= 8 && walk(layout<T>(), enc.data(), enc.size(), pos, f) && pos == enc.size();
  return f;
}

template <class T>
std::vector<std::uint8_t> encode(const T& m) {
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(m.getEncodedSize()));
  if (m.encode(buf.data(), 0, static_cast<int>(buf.size())) != static_cast<int>(buf.size()))
    buf.clear();
  return buf;
}

// Appends one event in the lcm-logger format (big-endian: sync word 0xEDA1DA01, int64 event
// number, int64 timestamp, int32 channel length, int32 data length, channel, data).
inline void append_log_event(std::string& out, std::int64_t eventnum, std::int64_t timestamp,
                             const std::string& channel, const std::uint8_t* data, std::size_t size) {
  std::uint8_t h[28];
  write_be(h, 4, 0xEDA1DA01);
  write_be(h + 4, 8, eventnum);
  write_be(h + 12, 8, timestamp);
  write_be(h + 20, 4, static_cast<std::int64_t>(channel.size()));
  write_be(h + 24, 4, static_cast<std::int64_t>(size));
  out.append(reinterpret_cast<const char*>(h), sizeof h);
  out += channel;
  out.append(reinterpret_cast<const char*>(data), size);
}

}  // namespace reflex::lcm_layout
