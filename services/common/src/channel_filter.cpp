#include "reflex/service/channel_filter.h"

#include <arpa/inet.h>
#include <dirent.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <stdexcept>

namespace reflex::service {

namespace {

constexpr std::uint32_t kUdpHeader = 8;       // [bytes] the filter sees the UDP header first
constexpr std::uint32_t kLcmShortHeader = 8;  // magic "LC02" + sequence number
constexpr std::uint32_t kLcmShortMagic = 0x4c433032;  // "LC02" big-endian (one datagram)
constexpr const char* kLcmDefaultGroup = "239.255.76.67:7667";  // LCM's udpm default

struct FilterState {
  bool enabled = false;
  int fd = -1;  // the instance's udpm receive socket, once found
  in_addr group{};
  std::uint16_t port_be = 0;
  std::vector<std::string> channels;
  std::vector<ino_t> preexisting;  // group:port sockets open before LCM made its own (inherited, ...)
  std::string note;
};

std::mutex g_mutex;
std::map<const lcm::LCM*, FilterState> g_filters;  // start-up only; never on the 1 kHz path

bool plain_channel(const std::string& c) {
  if (c.empty()) return false;
  for (char ch : c)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '/'))
      return false;
  return true;
}

// "udpm://239.255.76.67:7667?ttl=0" -> group and port; false if not udpm.
bool parse_udpm(std::string url, in_addr& group, std::uint16_t& port_be, std::string& why) {
  if (url.empty()) {
    const char* env = std::getenv("LCM_DEFAULT_URL");
    url = env && *env ? env : std::string("udpm://") + kLcmDefaultGroup;
  }
  const std::string scheme = "udpm://";
  if (url.rfind(scheme, 0) != 0) {
    why = "not udpm (" + url + ")";
    return false;
  }
  std::string net = url.substr(scheme.size());
  net = net.substr(0, net.find('?'));
  if (net.empty()) net = kLcmDefaultGroup;
  const auto colon = net.find(':');
  const std::string addr = net.substr(0, colon);
  const int port = colon == std::string::npos ? 7667 : std::atoi(net.c_str() + colon + 1);
  if (inet_aton(addr.c_str(), &group) == 0 || port <= 0 || port > 65535) {
    why = "cannot parse udpm address '" + net + "'";
    return false;
  }
  port_be = htons(static_cast<std::uint16_t>(port));
  return true;
}

// Datagram sockets of this process bound to the group's address and port: (fd, inode).
std::vector<std::pair<int, ino_t>> group_sockets(const FilterState& st, std::string& why) {
  std::vector<std::pair<int, ino_t>> found;
  DIR* d = opendir("/proc/self/fd");
  if (!d) {
    why = "cannot list /proc/self/fd";
    return found;
  }
  while (dirent* e = readdir(d)) {
    char* end = nullptr;
    const long fd = std::strtol(e->d_name, &end, 10);
    if (end == e->d_name || *end != '\0' || fd == dirfd(d)) continue;
    int type = 0;
    socklen_t len = sizeof type;
    if (getsockopt(static_cast<int>(fd), SOL_SOCKET, SO_TYPE, &type, &len) != 0 || type != SOCK_DGRAM)
      continue;
    sockaddr_in a{};
    len = sizeof a;
    if (getsockname(static_cast<int>(fd), reinterpret_cast<sockaddr*>(&a), &len) != 0 ||
        a.sin_family != AF_INET || a.sin_port != st.port_be || a.sin_addr.s_addr != st.group.s_addr)
      continue;
    struct stat sb {};
    if (fstat(static_cast<int>(fd), &sb) != 0) continue;
    found.emplace_back(static_cast<int>(fd), sb.st_ino);
  }
  closedir(d);
  return found;
}

// The udpm receive socket LCM made on the first subscription: bound to the group's address and
// port, not open before this instance was marked (an inherited descriptor, another library's
// socket) and not owned by another registered instance.
int find_receive_socket(const FilterState& st, std::string& why) {
  std::vector<int> found;
  for (const auto& [fd, ino] : group_sockets(st, why)) {
    if (std::find(st.preexisting.begin(), st.preexisting.end(), ino) != st.preexisting.end()) continue;
    bool owned = false;
    for (const auto& kv : g_filters) owned = owned || kv.second.fd == fd;
    if (!owned) found.push_back(fd);
  }
  if (found.size() != 1) {
    if (why.empty())
      why = found.empty() ? "no udpm receive socket found"
                          : "several new udpm receive sockets in this process (ambiguous)";
    return -1;
  }
  return found[0];
}

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& c : v) s += (s.empty() ? "" : ", ") + c;
  return s;
}

void turn_off(FilterState& st, const std::string& why) {
  if (st.fd >= 0 && setsockopt(st.fd, SOL_SOCKET, SO_DETACH_FILTER, nullptr, 0) != 0 && errno != ENOENT)
    throw std::runtime_error("LCM channel filter: cannot detach the filter from fd " +
                             std::to_string(st.fd) + ": " + std::strerror(errno));
  st.enabled = false;
  st.note = "LCM channel filter off: " + why;
}

}  // namespace

std::vector<sock_filter> channel_filter_program(const std::vector<std::string>& channels) {
  std::size_t longest = 0;
  for (const auto& c : channels) longest = std::max(longest, c.size() + 1);  // with the NUL
  const std::uint32_t min_len = kUdpHeader + kLcmShortHeader + static_cast<std::uint32_t>(longest);
  const sock_filter accept = BPF_STMT(BPF_RET | BPF_K, 0xffffffffu);
  std::vector<sock_filter> p;
  // Too short to compare every name without reading past the end (a failed load drops): pass.
  p.push_back(BPF_STMT(BPF_LD | BPF_W | BPF_LEN, 0));
  p.push_back(BPF_JUMP(BPF_JMP | BPF_JGE | BPF_K, min_len, 1, 0));
  p.push_back(accept);
  // Not a one-datagram LCM message (fragment, foreign): pass, LCM decides as before.
  p.push_back(BPF_STMT(BPF_LD | BPF_W | BPF_ABS, kUdpHeader));
  p.push_back(BPF_JUMP(BPF_JMP | BPF_JEQ | BPF_K, kLcmShortMagic, 1, 0));
  p.push_back(accept);
  // One block per channel: compare name + NUL in 4/2/1-byte loads; a mismatch jumps to the next.
  for (const auto& c : channels) {
    std::vector<std::uint8_t> b(c.begin(), c.end());
    b.push_back(0);
    std::vector<std::pair<sock_filter, std::uint32_t>> cmp;  // load, expected value
    for (std::size_t off = 0, n = 0; off < b.size(); off += n) {
      const std::size_t rest = b.size() - off;
      n = rest >= 4 ? 4 : rest >= 2 ? 2 : 1;
      std::uint32_t v = 0;
      for (std::size_t i = 0; i < n; ++i) v = (v << 8) | b[off + i];  // big-endian, as BPF loads
      const std::uint16_t size = n == 4 ? BPF_W : n == 2 ? BPF_H : BPF_B;
      const std::uint32_t k = kUdpHeader + kLcmShortHeader + static_cast<std::uint32_t>(off);
      cmp.push_back({BPF_STMT(BPF_LD | size | BPF_ABS, k), v});
    }
    const std::size_t block_len = 2 * cmp.size() + 1;  // load + jeq per chunk, then accept
    for (std::size_t i = 0; i < cmp.size(); ++i) {
      p.push_back(cmp[i].first);
      const std::size_t to_next = block_len - (2 * i + 2);  // instructions after this jeq to the next block
      p.push_back(BPF_JUMP(BPF_JMP | BPF_JEQ | BPF_K, cmp[i].second, 0, static_cast<std::uint8_t>(to_next)));
    }
    p.push_back(accept);
  }
  p.push_back(BPF_STMT(BPF_RET | BPF_K, 0));  // no channel matched: drop in the kernel
  return p;
}

void enable_channel_filter(lcm::LCM& lcm, const std::string& url) {
  std::lock_guard<std::mutex> lock(g_mutex);
  FilterState& st = g_filters[&lcm];
  st = FilterState();
  const char* env = std::getenv("REFLEX_LCM_FILTER");
  if (env && std::string(env) == "0") {
    st.note = "LCM channel filter off (REFLEX_LCM_FILTER=0)";
    return;
  }
  std::string why;
  if (!parse_udpm(url, st.group, st.port_be, why)) {
    st.note = "LCM channel filter off: " + why;
    return;
  }
  st.enabled = true;
  for (const auto& fi : group_sockets(st, why)) st.preexisting.push_back(fi.second);
  st.note = "LCM channel filter: no subscription yet";
}

void widen_channel_filter(lcm::LCM& lcm, const std::string& channel) {
  std::lock_guard<std::mutex> lock(g_mutex);
  auto it = g_filters.find(&lcm);
  if (it == g_filters.end() || !it->second.enabled) return;
  FilterState& st = it->second;
  if (!plain_channel(channel)) {
    turn_off(st, "subscription '" + channel + "' is a pattern");
    return;
  }
  if (std::find(st.channels.begin(), st.channels.end(), channel) == st.channels.end())
    st.channels.push_back(channel);
  if (st.fd < 0) {
    std::string why;
    st.fd = find_receive_socket(st, why);
    if (st.fd < 0) {
      turn_off(st, why);
      return;
    }
  }
  std::vector<sock_filter> prog = channel_filter_program(st.channels);
  sock_fprog fp{};
  fp.len = static_cast<unsigned short>(prog.size());
  fp.filter = prog.data();
  if (setsockopt(st.fd, SOL_SOCKET, SO_ATTACH_FILTER, &fp, sizeof fp) != 0) {
    const std::string err = std::strerror(errno);
    turn_off(st, "SO_ATTACH_FILTER on fd " + std::to_string(st.fd) + ": " + err);
    return;
  }
  st.note = "LCM channel filter (kernel, fd " + std::to_string(st.fd) + "): " + joined(st.channels);
}

void forget_channel_filter(const lcm::LCM& lcm) {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_filters.erase(&lcm);
}

int channel_filter_fd(const lcm::LCM& lcm) {
  std::lock_guard<std::mutex> lock(g_mutex);
  auto it = g_filters.find(&lcm);
  return it == g_filters.end() || !it->second.enabled ? -1 : it->second.fd;
}

std::string channel_filter_note(const lcm::LCM& lcm) {
  std::lock_guard<std::mutex> lock(g_mutex);
  auto it = g_filters.find(&lcm);
  return it == g_filters.end() ? "LCM channel filter off: not enabled for this instance" : it->second.note;
}

}  // namespace reflex::service
