// Cost of authentication per message (issue 19 goal: sign + verify <= 2 us at 1 kHz): keyed
// BLAKE2b-128 over the pipeline's real message sizes, encoded by the generated types.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

#include "reflex/joints_t.hpp"
#include "reflex/state_t.hpp"
#include "reflex/wrench_t.hpp"
#include "reflex/service/auth.h"
#include "reflex/service/cli.h"

using namespace reflex::service;

template <class T>
void bench(const char* name, const char* channel, const T& msg, Authenticator& tx, Authenticator& rx) {
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(msg.getEncodedSize()) + kTrailerBytes);
  const int len = msg.encode(buf.data(), 0, static_cast<int>(buf.size()));
  const int slot = rx.channel_slot(channel);
  std::vector<double> ns;
  const int n = 200000;
  ns.reserve(n);
  for (int i = 0; i < n; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::size_t m = tx.sign(channel, buf.data(), static_cast<std::size_t>(len));
    std::size_t out = 0;
    Source src;
    const int v = rx.verify(slot, buf.data(), m, i, &out, &src);
    const auto t1 = std::chrono::steady_clock::now();
    if (v != Authenticator::kOk) {
      std::printf("verify failed: %s\n", Authenticator::verdict_name(v));
      return;
    }
    ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count());
  }
  std::sort(ns.begin(), ns.end());
  std::printf("%-8s %4d bytes  sign+verify  median %6.0f ns  p99 %6.0f ns  max %7.0f ns\n", name, len,
              ns[n / 2], ns[n * 99 / 100], ns.back());
}

int main(int argc, char** argv) {
  reflex::cli::Parser("bench-auth",
                      "The cost of authentication per message: sign + verify (keyed BLAKE2b-128, libsodium) of the\n"
                      "pipeline's joints, state and wrench messages at their real encoded sizes, 200000 each, no\n"
                      "network. Prints median / p99 / max in ns (goal: sign + verify <= 2 us).")
      .parse_or_exit(argc, argv);
  const std::string path = "/tmp/bench_auth_keys_" + std::to_string(getpid());
  {
    std::ofstream f(path);
    const char* names[] = {"bridge", "estimator", "detector", "safety", "operator"};
    for (int i = 0; i < 5; ++i) f << names[i] << " " << std::string(64, static_cast<char>('1' + i)) << "\n";
  }
  chmod(path.c_str(), 0600);
  const KeyFile keys = load_key_file(path);
  unlink(path.c_str());
  Authenticator bridge(keys, Source::kBridge), est(keys, Source::kEstimator),
      det(keys, Source::kDetector), rx(keys, Source::kSafety);
  reflex::joints_t j{};
  reflex::state_t s{};
  s.n_states = 15;
  s.p_diag.assign(15, 0.0);
  reflex::wrench_t w{};
  w.n_methods = 8;
  w.methods.resize(8);
  for (auto& e : w.methods) e.method = "mo_k135";
  std::printf("bench-auth: keyed BLAKE2b-128 (libsodium), 200000 messages each\n");
  bench("joints", "REFLEX_JOINTS", j, bridge, rx);
  bench("state", "REFLEX_STATE", s, est, rx);
  bench("wrench", "REFLEX_WRENCH", w, det, rx);
  return 0;
}
