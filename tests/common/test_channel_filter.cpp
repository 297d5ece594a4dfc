// Kernel-side LCM channel filter: the BPF program's logic (run by a small interpreter of the
// instructions it uses) and, inside tools/netns-run, the real kernel dropping unsubscribed
// channels on a udpm socket while the subscribed ones all arrive.
#include <catch2/catch.hpp>
#include <sys/socket.h>
#include <sys/stat.h>
#include <csignal>
#include <unistd.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "counting_handler.h"
#include "reflex/service/channel_filter.h"
#include "reflex/service/runtime.h"

using namespace reflex::service;

namespace {

// Returns the program's verdict (bytes to keep; 0 = drop) for a packet that starts with the UDP
// header, as the kernel runs UDP socket filters. A load past the end drops, as in the kernel.
std::uint32_t run_bpf(const std::vector<sock_filter>& p, const std::vector<std::uint8_t>& pkt) {
  std::uint32_t a = 0;
  for (std::size_t pc = 0; pc < p.size(); ++pc) {
    const sock_filter& f = p[pc];
    const std::uint16_t cls = BPF_CLASS(f.code);
    if (cls == BPF_RET) return f.k;
    if (cls == BPF_LD) {
      if (BPF_MODE(f.code) == BPF_LEN) {
        a = static_cast<std::uint32_t>(pkt.size());
        continue;
      }
      REQUIRE(BPF_MODE(f.code) == BPF_ABS);
      const std::size_t n = BPF_SIZE(f.code) == BPF_W ? 4 : BPF_SIZE(f.code) == BPF_H ? 2 : 1;
      if (f.k + n > pkt.size()) return 0;
      a = 0;
      for (std::size_t i = 0; i < n; ++i) a = (a << 8) | pkt[f.k + i];
      continue;
    }
    REQUIRE(cls == BPF_JMP);
    bool taken = false;
    if (BPF_OP(f.code) == BPF_JEQ) taken = a == f.k;
    else if (BPF_OP(f.code) == BPF_JGE) taken = a >= f.k;
    else FAIL("unexpected jump op");
    pc += taken ? f.jt : f.jf;
  }
  FAIL("program ran off its end");
  return 0;
}

std::vector<std::uint8_t> lcm_packet(const std::string& channel, std::size_t payload,
                                     const char* magic = "LC02") {
  std::vector<std::uint8_t> p(8, 0);  // UDP header
  p.insert(p.end(), magic, magic + 4);
  p.insert(p.end(), {0, 0, 0, 7});  // sequence number
  p.insert(p.end(), channel.begin(), channel.end());
  p.push_back(0);
  p.insert(p.end(), payload, 0xAB);
  return p;
}

std::uint64_t socket_drops(int fd) {
  struct stat st {};
  REQUIRE(fstat(fd, &st) == 0);
  std::ifstream in("/proc/net/udp");
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::vector<std::string> col;
    for (std::string w; ls >> w;) col.push_back(w);
    if (col.size() >= 13 && std::stoull(col[9]) == st.st_ino) return std::stoull(col.back());
  }
  FAIL("socket inode not in /proc/net/udp");
  return 0;
}

}  // namespace

TEST_CASE("channel filter program passes exactly the subscribed channels", "[channel_filter]") {
  const std::vector<std::string> ch = {"REFLEX_SAFETY", "REFLEX_STATUS", "AB", "ABCDE"};
  const auto p = channel_filter_program(ch);
  for (const auto& c : ch) CHECK(run_bpf(p, lcm_packet(c, 40)) != 0);
  // Prefixes, extensions and neighbours of the names are dropped.
  for (const char* c : {"REFLEX_SAFET", "REFLEX_SAFETY2", "REFLEX_STATE", "A", "ABC", "ABCD",
                        "ABCDEF", "REFLEX_JOINTS", "LCM_SELF_TEST"})
    CHECK(run_bpf(p, lcm_packet(c, 40)) == 0);
  // Fail open: fragments, foreign datagrams and packets too short to compare go to LCM.
  CHECK(run_bpf(p, lcm_packet("REFLEX_JOINTS", 40, "LC03")) != 0);
  CHECK(run_bpf(p, lcm_packet("REFLEX_JOINTS", 40, "XXXX")) != 0);
  CHECK(run_bpf(p, lcm_packet("REFLEX_SAFETY", 0)) != 0);
  CHECK(run_bpf(p, lcm_packet("X", 0)) != 0);
  // No channel: everything that could be compared is dropped.
  CHECK(run_bpf(channel_filter_program({}), lcm_packet("REFLEX_SAFETY", 40)) == 0);
}

TEST_CASE("udpm: the kernel drops unsubscribed channels, subscribed ones all arrive",
          "[channel_filter][lcm]") {
  const char* url = std::getenv("LCM_DEFAULT_URL");
  // ctest runs this through tools/netns-run (CROSSCOMPILING_EMULATOR).
  REQUIRE(std::getenv("REFLEX_IN_NETNS") != nullptr);
  REQUIRE(url != nullptr);
  REQUIRE(std::string(url).rfind("udpm://", 0) == 0);
  constexpr int kN = 200;
  auto rx = make_lcm("", "test");
  int got = 0, other = 0;
  using H = reflex::test::CountingHandler;
  H h{&got}, ho{&other};
  lcm::Subscription* s1 = subscribe(*rx, "CF_WANTED", &H::on, &h);
  REQUIRE(s1 != nullptr);
  s1->setQueueCapacity(kN);  // all are published before the first is handled
  const int fd = channel_filter_fd(*rx);
  INFO(channel_filter_note(*rx));
  REQUIRE(fd >= 0);
  lcm::LCM tx("");
  REQUIRE(tx.good());
  const std::uint64_t drops0 = socket_drops(fd);
  const char payload[64] = {};
  for (int i = 0; i < kN; ++i) {
    tx.publish("CF_OTHER_CHANNEL", payload, sizeof payload);
    tx.publish("CF_WANTED", payload, sizeof payload);
  }
  for (int i = 0; i < 200 && got < kN; ++i) poll(*rx, 10000);
  CHECK(got == kN);
  CHECK(socket_drops(fd) - drops0 == kN);  // every other-channel datagram dropped in the kernel
  // Widening: a second subscription passes too.
  lcm::Subscription* s2 = subscribe(*rx, "CF_OTHER_CHANNEL", &H::on, &ho);
  REQUIRE(s2 != nullptr);
  s2->setQueueCapacity(kN);
  for (int i = 0; i < kN; ++i) tx.publish("CF_OTHER_CHANNEL", payload, sizeof payload);
  for (int i = 0; i < 200 && other < kN; ++i) poll(*rx, 10000);
  CHECK(other == kN);
  CHECK(socket_drops(fd) - drops0 == kN);
}

TEST_CASE("udpm: a burst while the receiver is stopped stays in its receive buffer",
          "[channel_filter][lcm]") {
  // The regression: with the kernel's default buffer (212992 B, ~250 datagrams) a service that
  // was descheduled for 20 ms while a lockstep bridge ran ahead lost hundreds of samples. Here
  // the receiving process (both of its threads) is stopped while the burst is sent.
  REQUIRE(std::getenv("REFLEX_IN_NETNS") != nullptr);
  long rmem_max = 0;
  std::ifstream("/proc/sys/net/core/rmem_max") >> rmem_max;
  if (rmem_max < kReceiveBufferBytes) {
    WARN("net.core.rmem_max = " << rmem_max << " B < " << kReceiveBufferBytes
                                << " B: nothing to check here (docs/design.md, receive buffers)");
    return;
  }
  constexpr int kN = 2000;  // 1 s of joints + IMU: ~8x the default buffer
  int ready[2], result[2];
  REQUIRE(pipe(ready) == 0);
  REQUIRE(pipe(result) == 0);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    auto rx = make_lcm("", "test");
    int got = 0;
    using H = reflex::test::CountingHandler;
    H h{&got};
    lcm::Subscription* s = subscribe(*rx, "CF_BURST", &H::on, &h);
    int rcvbuf = 0;
    socklen_t len = sizeof rcvbuf;
    const int fd = channel_filter_fd(*rx);
    if (s) s->setQueueCapacity(kN);
    if (!s || fd < 0 || getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, &len) != 0) _exit(2);
    if (write(ready[1], &rcvbuf, sizeof rcvbuf) != sizeof rcvbuf) _exit(2);
    for (int idle = 0; got < kN && idle < 50;) {
      bool handled = false;
      poll(*rx, 20000, &handled);
      idle = handled ? 0 : idle + 1;
    }
    if (write(result[1], &got, sizeof got) != sizeof got) _exit(2);
    _exit(0);
  }
  int rcvbuf = 0, got = -1;
  REQUIRE(read(ready[0], &rcvbuf, sizeof rcvbuf) == sizeof rcvbuf);
  CHECK(rcvbuf >= 2 * kReceiveBufferBytes);  // the kernel grants twice the request
  REQUIRE(kill(pid, SIGSTOP) == 0);
  int st = 0;
  REQUIRE(waitpid(pid, &st, WUNTRACED) == pid);
  REQUIRE(WIFSTOPPED(st));
  {
    lcm::LCM tx("");
    REQUIRE(tx.good());
    const char payload[200] = {};  // a joints_t with its MAC is ~200 B
    for (int i = 0; i < kN; ++i) tx.publish("CF_BURST", payload, sizeof payload);
  }
  REQUIRE(kill(pid, SIGCONT) == 0);
  REQUIRE(read(result[0], &got, sizeof got) == sizeof got);
  REQUIRE(waitpid(pid, &st, 0) == pid);
  CHECK(got == kN);
  for (int f : {ready[0], ready[1], result[0], result[1]}) close(f);
}

TEST_CASE("udpm: a group socket open before the instance (inherited, unregistered) is not taken",
          "[channel_filter][lcm]") {
  REQUIRE(std::getenv("REFLEX_IN_NETNS") != nullptr);
  lcm::LCM other("");  // not marked for filtering: its receive socket must stay unfiltered
  using H = reflex::test::CountingHandler;
  int got_other = 0, got_rx = 0;
  H ho{&got_other}, hr{&got_rx};
  REQUIRE(other.subscribe("CF_PRE", &H::on, &ho) != nullptr);
  auto rx = make_lcm("", "test");
  REQUIRE(subscribe(*rx, "CF_RX", &H::on, &hr) != nullptr);
  INFO(channel_filter_note(*rx));
  REQUIRE(channel_filter_fd(*rx) >= 0);
  lcm::LCM tx("");
  const char payload[32] = {};
  tx.publish("CF_PRE", payload, sizeof payload);
  tx.publish("CF_RX", payload, sizeof payload);
  for (int i = 0; i < 100 && (got_other < 1 || got_rx < 1); ++i) {
    other.handleTimeout(5);
    poll(*rx, 5000);
  }
  CHECK(got_other == 1);  // the unregistered instance still gets its channel
  CHECK(got_rx == 1);
}

TEST_CASE("channel filter stays off where it cannot apply", "[channel_filter]") {
  auto mem = make_lcm("memq://", "test");
  CHECK(channel_filter_fd(*mem) == -1);
  CHECK(channel_filter_note(*mem).find("not udpm") != std::string::npos);
}
