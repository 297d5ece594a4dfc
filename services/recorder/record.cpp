#include "record.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace reflex::record {
namespace {

std::uint32_t be32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         std::uint32_t{p[3]};
}
std::uint16_t be16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}
void put32(std::vector<std::uint8_t>& b, std::uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) b.push_back(static_cast<std::uint8_t>(v >> s));
}
void put64(std::vector<std::uint8_t>& b, std::uint64_t v) {
  for (int s = 56; s >= 0; s -= 8) b.push_back(static_cast<std::uint8_t>(v >> s));
}

// Length of the NUL-terminated channel at p (at most n bytes available), or -1 if there is no
// NUL within the channel limit.
long channel_len(const std::uint8_t* p, std::size_t n) {
  const std::size_t lim = n < kMaxChannel + 1 ? n : kMaxChannel + 1;
  const void* z = std::memchr(p, 0, lim);
  return z ? static_cast<long>(static_cast<const std::uint8_t*>(z) - p) : -1;
}

constexpr std::size_t kShortHeader = 8;
constexpr std::size_t kLongHeader = 20;
constexpr std::uint32_t kLogSync = 0xEDA1DA01u;

}  // namespace

bool Reassembler::feed(const std::uint8_t* d, std::size_t n, std::uint64_t sender,
                       std::int64_t utime, Message& out) {
  ++c_.datagrams;
  ++tick_;
  if (n < kShortHeader) {
    ++c_.not_lcm;
    return false;
  }
  const std::uint32_t magic = be32(d);
  if (magic == kMagicLong) return fragment(d, n, sender, utime, out);
  if (magic != kMagicShort) {
    ++c_.not_lcm;
    return false;
  }
  const long len = channel_len(d + kShortHeader, n - kShortHeader);
  if (len < 0) {
    ++c_.malformed;
    return false;
  }
  const std::size_t off = kShortHeader + static_cast<std::size_t>(len) + 1;
  out.channel = std::string_view(reinterpret_cast<const char*>(d + kShortHeader),
                                 static_cast<std::size_t>(len));
  out.data = d + off;
  out.size = n - off;
  out.utime = utime;
  ++c_.short_messages;
  return true;
}

std::size_t Reassembler::bytes_in_progress() const {
  std::size_t b = 0;
  for (const Slot& s : slots_)
    if (s.used) b += s.size;
  return b;
}

Reassembler::Slot* Reassembler::slot_for(std::uint64_t sender, std::uint32_t seqno,
                                         std::uint32_t size, std::uint16_t n_fragments) {
  for (Slot& s : slots_) {
    if (!s.used || s.sender != sender || s.seqno != seqno) continue;
    if (s.size == size && s.n_fragments == n_fragments) return &s;
    s.used = false;  // same key, other shape: the sender restarted its numbering
    ++c_.fragments_abandoned;
  }
  // Room for the new message: free slots first, then give up the oldest incomplete ones.
  for (;;) {
    Slot* free_slot = nullptr;
    Slot* oldest = nullptr;
    for (Slot& s : slots_) {
      if (!s.used) {
        if (!free_slot) free_slot = &s;
      } else if (!oldest || s.age < oldest->age) {
        oldest = &s;
      }
    }
    if (free_slot && bytes_in_progress() + size <= kMaxFragmentedBytes) {
      Slot& s = *free_slot;
      s.used = true;
      s.sender = sender;
      s.seqno = seqno;
      s.size = size;
      s.n_fragments = n_fragments;
      s.remaining = n_fragments;
      s.age = tick_;
      s.channel[0] = '\0';
      s.data.assign(size, 0);
      s.got.assign(n_fragments, false);
      return &s;
    }
    if (!oldest) return nullptr;
    oldest->used = false;
    ++c_.fragments_abandoned;
  }
}

bool Reassembler::fragment(const std::uint8_t* d, std::size_t n, std::uint64_t sender,
                           std::int64_t utime, Message& out) {
  ++c_.fragments;
  if (n < kLongHeader) {
    ++c_.malformed;
    return false;
  }
  const std::uint32_t seqno = be32(d + 4);
  const std::uint32_t size = be32(d + 8);
  const std::uint32_t offset = be32(d + 12);
  const std::uint16_t no = be16(d + 16);
  const std::uint16_t count = be16(d + 18);
  const std::uint8_t* p = d + kLongHeader;
  std::size_t psz = n - kLongHeader;
  if (count == 0 || no >= count || size > kMaxFragmentedBytes) {
    ++c_.malformed;
    return false;
  }
  long len = -1;
  if (no == 0) {
    len = channel_len(p, psz);
    if (len < 0) {
      ++c_.malformed;
      return false;
    }
    p += len + 1;
    psz -= static_cast<std::size_t>(len) + 1;
  }
  if (offset > size || psz > size - offset) {
    ++c_.malformed;
    return false;
  }
  Slot* s = slot_for(sender, seqno, size, count);
  if (!s) {
    ++c_.fragments_abandoned;
    return false;
  }
  if (s->got[no]) return false;  // a repeated fragment
  s->got[no] = true;
  --s->remaining;
  if (psz) std::memcpy(s->data.data() + offset, p, psz);
  if (len >= 0) {
    std::memcpy(s->channel, d + kLongHeader, static_cast<std::size_t>(len));
    s->channel[len] = '\0';
  }
  if (s->remaining > 0) return false;
  // Complete: hand the buffer over (swapped, so both keep their capacity for reuse).
  std::swap(done_.data, s->data);
  std::memcpy(done_.channel, s->channel, sizeof done_.channel);
  s->used = false;
  out.channel = std::string_view(done_.channel);
  out.data = done_.data.data();
  out.size = done_.data.size();
  out.utime = utime;
  ++c_.fragmented_messages;
  return true;
}

LogWriter::LogWriter(std::size_t buffer_bytes) : cap_(buffer_bytes) { buf_.reserve(cap_); }

LogWriter::~LogWriter() {
  if (fd_ >= 0) ::close(fd_);
}

bool LogWriter::open(const std::string& path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  return fd_ >= 0;
}

bool LogWriter::write_all(const std::uint8_t* p, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd_, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}

bool LogWriter::append(const Message& m) {
  const std::size_t header = 4 + 8 + 8 + 4 + 4 + m.channel.size();
  if (buf_.size() + header + m.size > cap_ && !flush()) return false;
  put32(buf_, kLogSync);
  put64(buf_, static_cast<std::uint64_t>(events_));
  put64(buf_, static_cast<std::uint64_t>(m.utime));
  put32(buf_, static_cast<std::uint32_t>(m.channel.size()));
  put32(buf_, static_cast<std::uint32_t>(m.size));
  buf_.insert(buf_.end(), m.channel.begin(), m.channel.end());
  if (header + m.size > cap_) {  // larger than the buffer: straight to the file
    if (!flush() || !write_all(m.data, m.size)) return false;
  } else {
    buf_.insert(buf_.end(), m.data, m.data + m.size);
  }
  ++events_;
  bytes_ += static_cast<std::int64_t>(header + m.size);
  return true;
}

bool LogWriter::flush() {
  if (buf_.empty()) return true;
  const bool ok = write_all(buf_.data(), buf_.size());
  buf_.clear();
  return ok;
}

bool LogWriter::sync() { return flush() && ::fdatasync(fd_) == 0; }

bool LogWriter::close() {
  if (fd_ < 0) return true;
  const bool ok = sync();
  const bool closed = ::close(fd_) == 0;
  fd_ = -1;
  return ok && closed;
}

bool parse_udpm_url(const std::string& url, UdpmUrl& out, std::string& error) {
  const std::string scheme = "udpm://";
  const auto fail = [&](const std::string& why) {
    error = "'" + url + "': " + why + " (expected udpm://ADDR:PORT[?ttl=N&recv_buf_size=BYTES])";
    return false;
  };
  if (url.compare(0, scheme.size(), scheme) != 0) return fail("not a udpm URL");
  const std::string rest = url.substr(scheme.size());
  const std::size_t q = rest.find('?');
  const std::string hostport = rest.substr(0, q);
  const std::size_t colon = hostport.rfind(':');
  if (colon == std::string::npos) return fail("no port");
  out.address = hostport.substr(0, colon);
  in_addr a{};
  if (inet_pton(AF_INET, out.address.c_str(), &a) != 1) return fail("address is not an IPv4 address");
  if (!IN_MULTICAST(ntohl(a.s_addr))) return fail("address " + out.address + " is not multicast");
  const std::string port = hostport.substr(colon + 1);
  char* end = nullptr;
  const long p = std::strtol(port.c_str(), &end, 10);
  if (port.empty() || *end != '\0' || p < 1 || p > 65535) return fail("port '" + port + "' not in 1..65535");
  out.port = static_cast<std::uint16_t>(p);
  out.recv_buf_size = 0;
  if (q == std::string::npos) return true;
  std::string opts = rest.substr(q + 1);
  std::size_t pos = 0;
  while (pos <= opts.size()) {
    const std::size_t amp = opts.find('&', pos);
    const std::string kv = opts.substr(pos, amp == std::string::npos ? std::string::npos : amp - pos);
    pos = amp == std::string::npos ? opts.size() + 1 : amp + 1;
    if (kv.empty()) continue;
    const std::size_t eq = kv.find('=');
    const std::string key = kv.substr(0, eq);
    const std::string val = eq == std::string::npos ? "" : kv.substr(eq + 1);
    const long long v = std::strtoll(val.c_str(), &end, 0);
    const bool number = !val.empty() && *end == '\0';
    if (key == "ttl") {
      if (!number || v < 0 || v > 255) return fail("ttl '" + val + "' not in 0..255");
    } else if (key == "recv_buf_size") {
      if (!number || v < 1 || v > (1LL << 31) - 1) return fail("recv_buf_size '" + val + "' not in 1..2^31-1");
      out.recv_buf_size = v;
    } else {
      return fail("unknown option '" + key + "'");
    }
  }
  return true;
}

void ChannelCounts::add(std::string_view channel) {
  for (auto& e : v_)
    if (e.first == channel) {
      ++e.second;
      return;
    }
  v_.emplace_back(std::string(channel), 1);
}

std::string json_str(const std::string& s) {
  std::string o = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') {
      o += '\\';
      o += ch;
    } else if (static_cast<unsigned char>(ch) < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", ch);
      o += b;
    } else {
      o += ch;
    }
  }
  return o + "\"";
}

}  // namespace reflex::record
