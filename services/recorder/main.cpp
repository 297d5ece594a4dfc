// reflex-record: records every channel of an LCM udpm group into an LCM log file, every datagram
// byte for byte. It reads the multicast socket itself (no LCM receive thread, no LCM subscription
// queue) with a large kernel receive buffer, so a stall of the recorder (scheduling, a slow write)
// only lets datagrams wait in the kernel; writes are buffered. Why not lcm-logger: docs/design.md,
// "Recording".
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "record.h"
#include "reflex/service/cli.h"

namespace {

const char* kProg = "reflex-record";
constexpr const char* kLcmDefaultUrl = "udpm://239.255.76.67:7667?ttl=0";
constexpr int kBatch = 64;                   // datagrams per recvmmsg
constexpr std::size_t kDatagramMax = 65536;  // [bytes] largest UDP payload + 1
constexpr std::int64_t kDefaultRcvbuf = 64LL << 20;  // [bytes] ~17 s of the 1 kHz pipeline (design.md)

std::atomic<int> g_signals{0};
void on_signal(int) { ++g_signals; }

std::int64_t now_us(clockid_t c) {
  timespec t{};
  clock_gettime(c, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1000000 + t.tv_nsec / 1000;
}

// The socket's own drop counter (/proc/net/udp "drops" of the inode): datagrams the kernel
// discarded for this socket (receive buffer full). -1 if not found. (SO_RXQ_OVFL's count comes
// with each datagram as of its queueing, so it misses drops after the last one received.)
long long proc_drops(int fd) {
  struct stat st {};
  if (fstat(fd, &st) != 0) return -1;
  std::ifstream f("/proc/net/udp");
  std::string line;
  std::getline(f, line);
  while (std::getline(f, line)) {
    std::istringstream is(line);
    // sl local rem st tx:rx tr:when retrnsmt uid timeout inode ref pointer drops
    std::string tok[13];
    for (auto& t : tok) is >> t;
    if (tok[9] == std::to_string(st.st_ino)) return std::atoll(tok[12].c_str());
  }
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace reflex::record;
  std::string out, url, stats_path;
  bool force = false;
  long long rcvbuf = 0, flush_ms = 500, drain_ms = 5, linger_ms = 250;
  double duration_s = 0;
  namespace cli = reflex::cli;
  cli::Parser p(kProg,
                "Records every channel of an LCM udpm group into the LCM log FILE (the format of lcm-logger,\n"
                "read by lcm-logplayer, lcm.EventLog and the reflex tools), each message's bytes exactly as\n"
                "published, with the kernel's receive time. The file is written as FILE.partial and renamed\n"
                "to FILE when the recording ends (SIGINT, SIGTERM or --duration); counts and losses are\n"
                "printed at the end (and written to --stats).");
  p.text("out", "FILE", "the log to write (required)", &out)
      .option("force", "overwrite FILE if it exists", &force)
      .text("lcm-url", "URL", std::string("udpm://ADDR:PORT[?ttl=N&recv_buf_size=BYTES]; default LCM_DEFAULT_URL, then ") +
                                  kLcmDefaultUrl, &url)
      .integer("rcvbuf", "BYTES", "kernel receive buffer (default: the URL's recv_buf_size, else 64 MiB; "
                                  "beyond net.core.rmem_max needs CAP_NET_ADMIN)", &rcvbuf, 4096, (1LL << 31) - 1)
      .integer("flush-ms", "MS", "write buffered events at least every MS ms (default 500; 0: only when "
                                 "the 1 MiB buffer fills and at the end)", &flush_ms, 0, 3600000)
      .integer("drain-ms", "MS", "read the socket every MS ms (default 5): a publisher's datagram then wakes "
                                 "nobody, the receive buffer holds it until the next read; 0: wake on each datagram",
               &drain_ms, 0, 1000)
      .integer("linger-ms", "MS", "after SIGINT/SIGTERM, record MS ms more (default 250): the last messages "
                                  "of publishers stopped at the same moment; a second signal ends at once",
               &linger_ms, 0, 60000)
      .number("duration", "S", "stop after S seconds (default: until SIGINT/SIGTERM)", &duration_s, 1e-6, 1e7)
      .text("stats", "FILE", "write the counters as JSON at the end", &stats_path);
  p.parse_or_exit(argc, argv);
  if (out.empty()) {
    std::cerr << kProg << ": --out FILE is required (see --help)\n";
    return 2;
  }
  if (url.empty()) {
    const char* env = std::getenv("LCM_DEFAULT_URL");
    url = env && *env ? env : kLcmDefaultUrl;
  }
  UdpmUrl u;
  std::string err;
  if (!parse_udpm_url(url, u, err)) {
    std::cerr << kProg << ": --lcm-url " << err << "\n";
    return 2;
  }
  if (rcvbuf == 0) rcvbuf = u.recv_buf_size ? u.recv_buf_size : kDefaultRcvbuf;
  struct stat st {};
  if (!force && stat(out.c_str(), &st) == 0) {
    std::cerr << kProg << ": " << out << " exists (--force overwrites it)\n";
    return 2;
  }

  // The group's socket, as LCM's udpm opens it (reuse address and port: every LCM process on the
  // host binds the same port), plus receive timestamps and the kernel's drop count.
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    std::perror("reflex-record: socket");
    return 1;
  }
  const int one = 1;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  setsockopt(fd, SOL_SOCKET, SO_REUSEPORT, &one, sizeof one);
  const int want = static_cast<int>(rcvbuf);
  // SO_RCVBUFFORCE passes net.core.rmem_max where permitted (CAP_NET_ADMIN); else SO_RCVBUF.
  if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &want, sizeof want) != 0)
    setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &want, sizeof want);
  int have = 0;
  socklen_t hl = sizeof have;
  getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &have, &hl);  // the kernel reports twice the usable size
  setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &one, sizeof one);
  setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_ANY);
  addr.sin_port = htons(u.port);
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    std::cerr << kProg << ": bind to port " << u.port << ": " << std::strerror(errno) << "\n";
    return 1;
  }
  ip_mreq mreq{};
  inet_pton(AF_INET, u.address.c_str(), &mreq.imr_multiaddr);
  mreq.imr_interface.s_addr = htonl(INADDR_ANY);
  if (setsockopt(fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mreq, sizeof mreq) != 0) {
    std::cerr << kProg << ": join " << u.address << ": " << std::strerror(errno)
              << " (is there a multicast route? e.g. ip route add 224.0.0.0/4 dev lo)\n";
    return 1;
  }

  const std::string partial = out + ".partial";
  LogWriter log;
  if (!log.open(partial)) {
    std::cerr << kProg << ": cannot create " << partial << ": " << std::strerror(errno) << "\n";
    return 1;
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;  // no SA_RESTART: a signal ends the poll at once
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  // The kernel doubles the value asked for (bookkeeping overhead) and reports the limit it
  // charges the queued datagrams' memory against.
  std::cerr << kProg << ": recording " << u.address << ":" << u.port << " into " << out
            << " (receive buffer: asked " << want << " bytes, kernel limit " << have << " bytes";
  if (have < 2LL * want)
    std::cerr << ", less than asked: raise net.core.rmem_max or run with CAP_NET_ADMIN";
  std::cerr << ")" << std::endl;

  // Receive buffers for one batch, allocated once.
  std::vector<std::uint8_t> bufs(static_cast<std::size_t>(kBatch) * kDatagramMax);
  constexpr std::size_t kCtl = CMSG_SPACE(sizeof(timeval)) + CMSG_SPACE(sizeof(std::uint32_t)) + 64;
  std::vector<std::uint8_t> ctl(static_cast<std::size_t>(kBatch) * kCtl);
  std::vector<mmsghdr> msgs(kBatch);
  std::vector<iovec> iov(kBatch);
  std::vector<sockaddr_in> from(kBatch);

  Reassembler rs;
  ChannelCounts counts;
  long long kernel_drops = 0;
  std::int64_t max_batch = 0;
  bool write_failed = false;
  const std::int64_t t0 = now_us(CLOCK_MONOTONIC);
  const std::int64_t t_end = duration_s > 0 ? t0 + static_cast<std::int64_t>(duration_s * 1e6) : -1;
  std::int64_t last_flush = t0;
  bool stopping = false;
  std::int64_t t_linger_end = -1;  // set by the first signal
  for (;;) {
    std::int64_t now = now_us(CLOCK_MONOTONIC);
    const int sigs = g_signals.load();
    if (sigs > 0 && t_linger_end < 0) t_linger_end = now + linger_ms * 1000;
    if (sigs > 1 || (sigs > 0 && now >= t_linger_end) || (t_end > 0 && now >= t_end)) stopping = true;
    if (!stopping && drain_ms > 0) {
      // Timer-driven: a publisher's datagram finds no waiter on the socket, so it wakes nobody.
      const timespec ts{static_cast<time_t>(drain_ms / 1000), static_cast<long>(drain_ms % 1000) * 1000000};
      nanosleep(&ts, nullptr);  // a signal cuts it short
    } else if (!stopping) {
      std::int64_t wait_us = 100000;  // bounded: a signal between the check and the poll
      if (t_end > 0) wait_us = std::min(wait_us, t_end - now);
      if (t_linger_end > 0) wait_us = std::min(wait_us, t_linger_end - now);
      pollfd p{fd, POLLIN, 0};
      const int r = poll(&p, 1, static_cast<int>(std::max<std::int64_t>(0, wait_us) / 1000 + 1));
      if (r < 0 && errno != EINTR) {
        std::perror("reflex-record: poll");
        break;
      }
    }
    // Everything queued now (after a stop: the rest in the kernel buffer, then the end).
    int n = 0;
    do {
      for (int i = 0; i < kBatch; ++i) {
        iov[i] = {bufs.data() + static_cast<std::size_t>(i) * kDatagramMax, kDatagramMax - 1};
        msghdr& h = msgs[i].msg_hdr;
        h = {};
        h.msg_name = &from[i];
        h.msg_namelen = sizeof from[i];
        h.msg_iov = &iov[i];
        h.msg_iovlen = 1;
        h.msg_control = ctl.data() + static_cast<std::size_t>(i) * kCtl;
        h.msg_controllen = kCtl;
      }
      n = recvmmsg(fd, msgs.data(), kBatch, MSG_DONTWAIT, nullptr);
      if (n < 0) {
        if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)
          std::perror("reflex-record: recvmmsg");
        break;
      }
      if (n > max_batch) max_batch = n;
      for (int i = 0; i < n; ++i) {
        msghdr& h = msgs[i].msg_hdr;
        std::int64_t utime = 0;
        for (cmsghdr* c = CMSG_FIRSTHDR(&h); c; c = CMSG_NXTHDR(&h, c)) {
          if (c->cmsg_level != SOL_SOCKET) continue;
          if (c->cmsg_type == SCM_TIMESTAMP) {
            timeval tv{};
            std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
            utime = static_cast<std::int64_t>(tv.tv_sec) * 1000000 + tv.tv_usec;
          } else if (c->cmsg_type == SO_RXQ_OVFL) {
            std::uint32_t d = 0;
            std::memcpy(&d, CMSG_DATA(c), sizeof d);
            if (d > kernel_drops) kernel_drops = d;
          }
        }
        if (utime == 0) utime = now_us(CLOCK_REALTIME);
        const std::uint64_t sender =
            (std::uint64_t{ntohl(from[i].sin_addr.s_addr)} << 16) | ntohs(from[i].sin_port);
        Message m;
        const auto* d = static_cast<const std::uint8_t*>(iov[i].iov_base);
        if (!rs.feed(d, msgs[i].msg_len, sender, utime, m)) continue;
        counts.add(m.channel);
        if (!write_failed && !log.append(m)) {
          write_failed = true;
          std::cerr << kProg << ": writing " << partial << ": " << std::strerror(errno)
                    << "; recording stopped\n";
        }
      }
    } while (n == kBatch);
    if (write_failed) break;
    if (stopping) break;
    now = now_us(CLOCK_MONOTONIC);
    if (flush_ms > 0 && log.pending() > 0 && now - last_flush >= flush_ms * 1000) {
      if (!log.flush()) {
        std::cerr << kProg << ": writing " << partial << ": " << std::strerror(errno) << "\n";
        write_failed = true;
        break;
      }
      last_flush = now;
    }
  }
  const long long pd = proc_drops(fd);
  if (pd > kernel_drops) kernel_drops = pd;
  close(fd);
  const bool closed = log.close();
  bool renamed = false;
  if (!write_failed && closed) {
    renamed = std::rename(partial.c_str(), out.c_str()) == 0;
    if (!renamed) std::cerr << kProg << ": rename " << partial << " -> " << out << ": " << std::strerror(errno) << "\n";
  } else if (!closed) {
    std::cerr << kProg << ": closing " << partial << ": " << std::strerror(errno) << "\n";
  }
  const ParseCounters& c = rs.counters();
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  const double cpu_s = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                       1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  std::ostringstream js;
  js << "{\n  \"file\": " << json_str(renamed ? out : partial) << ",\n  \"complete_file\": "
     << (renamed ? "true" : "false") << ",\n  \"events\": " << log.events()
     << ",\n  \"bytes\": " << log.bytes() << ",\n  \"kernel_drops\": " << kernel_drops
     << ",\n  \"rcvbuf_bytes\": " << have << ",\n  \"datagrams\": " << c.datagrams
     << ",\n  \"fragments\": " << c.fragments << ",\n  \"fragmented_messages\": "
     << c.fragmented_messages << ",\n  \"fragments_abandoned\": " << c.fragments_abandoned
     << ",\n  \"not_lcm\": " << c.not_lcm << ",\n  \"malformed\": " << c.malformed
     << ",\n  \"max_batch\": " << max_batch << ",\n  \"drain_ms\": " << drain_ms
     << ",\n  \"cpu_s\": " << cpu_s << ",\n  \"wall_s\": "
     << 1e-6 * static_cast<double>(now_us(CLOCK_MONOTONIC) - t0)
     << ",\n  \"voluntary_switches\": " << ru.ru_nvcsw << ",\n  \"channels\": {";
  bool first = true;
  for (const auto& e : counts.all()) {
    js << (first ? "\n    " : ",\n    ") << json_str(e.first) << ": " << e.second;
    first = false;
  }
  js << (first ? "}" : "\n  }") << "\n}\n";
  std::cerr << kProg << ": " << log.events() << " events (" << log.bytes() << " bytes) in "
            << (renamed ? out : partial) << "; kernel drops " << kernel_drops << ", datagrams "
            << c.datagrams << ", not LCM " << c.not_lcm << ", malformed " << c.malformed
            << ", fragmented messages " << c.fragmented_messages << " (" << c.fragments_abandoned
            << " incomplete given up); largest batch " << max_batch << "\n";
  if (!stats_path.empty()) {
    const std::string tmp = stats_path + ".tmp";
    std::ofstream f(tmp);
    f << js.str();
    f.close();
    if (!f || std::rename(tmp.c_str(), stats_path.c_str()) != 0) {
      std::cerr << kProg << ": cannot write " << stats_path << "\n";
      return 1;
    }
  }
  return renamed ? 0 : 1;
}
