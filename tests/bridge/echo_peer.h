// Test helper: runs reflex-bridge as a child process and stands in for the pipeline as its
// safety peer over the real LCM transport (inside tools/netns-run): answers every REFLEX_JOINTS
// sample k with a safety_cmd_t answering k (RUN unless a hook says otherwise) and records what
// the bridge publishes.
#pragma once

#include <lcm/lcm-cpp.hpp>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "reflex/imu_t.hpp"
#include "reflex/service/runtime.h"
#include "reflex/joints_t.hpp"
#include "reflex/safety_cmd_t.hpp"
#include "reflex/status_t.hpp"
#include "reflex/truth_t.hpp"

namespace reflex::bridge_test {

struct RunResult {
  int exit_code = -1;
  std::string stderr_text;
  std::vector<reflex::truth_t> truth;
  std::vector<reflex::status_t> status;
  std::vector<std::string> imu_raw, joints_raw;  // encoded bytes, in arrival order
  std::int64_t answered = 0;
  double wall_s = 0.0;  // fork to exit and the final drain: includes the bridge's start-up
  // Wall time between the first and the last joints sample received: the stepping alone.
  double first_joints_s = -1.0, last_joints_s = -1.0;
  std::int64_t first_seq = -1, last_seq = -1;
};

class EchoPeer {
 public:
  // Return false to leave sample k unanswered; may edit the command.
  std::function<bool(std::int64_t k, reflex::safety_cmd_t& cmd)> hook;
  // Called after sample k (answered or not; e.g. to publish garbage).
  std::function<void(std::int64_t k, lcm::LCM& lcm)> after;
  bool record = true;
  bool spin = false;  // busy-poll instead of blocking (benchmark: no wake-up latency)

  // minimal: subscribe to REFLEX_JOINTS only (the benchmark's peer), record nothing else.
  // The peer filters its channels in the kernel as the services do (channel_filter.h).
  // The peer signs as the safety service with a test key file that the bridge child gets too
  // (REFLEX_KEYS): the bridge obeys only authenticated safety commands.
  explicit EchoPeer(const std::string& url = "", bool minimal = false) : lcm_(url) {
    service::enable_channel_filter(lcm_, url);
    keys_path_ = test_key_file();
    service::attach_authenticator(
        lcm_, std::make_unique<service::Authenticator>(service::load_key_file(keys_path_),
                                                       service::Source::kSafety));
    service::subscribe(lcm_, "REFLEX_JOINTS", &EchoPeer::on_joints, this);
    if (minimal) {
      record = false;
      return;
    }
    service::subscribe(lcm_, "REFLEX_IMU", &EchoPeer::on_imu, this);
    service::subscribe(lcm_, "REFLEX_TRUTH", &EchoPeer::on_truth, this);
    service::subscribe(lcm_, "REFLEX_STATUS", &EchoPeer::on_status, this);
  }
  ~EchoPeer() {
    service::forget_authenticator(lcm_);
    service::forget_channel_filter(lcm_);
  }
  // A key file with every source's key (mode 0600), the same for every peer of this process.
  static std::string test_key_file() {
    static const std::string path = [] {
      const std::string p = "/tmp/reflex_echo_peer_keys_" + std::to_string(getpid());
      std::ofstream f(p);
      const char* names[] = {"bridge", "estimator", "detector", "safety", "operator"};
      for (int i = 0; i < 5; ++i) f << names[i] << " " << std::string(64, static_cast<char>('a' + i)) << "\n";
      f.close();
      chmod(p.c_str(), 0600);
      return p;
    }();
    return path;
  }
  const std::string& keys_path() const { return keys_path_; }
  EchoPeer(const EchoPeer&) = delete;
  EchoPeer& operator=(const EchoPeer&) = delete;
  bool good() const { return lcm_.good(); }

  RunResult run(const std::vector<std::string>& args, double wall_limit_s = 120.0) {
    res_ = RunResult();
    char errpath[] = "/tmp/reflex_bridge_stderr_XXXXXX";
    const int errfd = mkstemp(errpath);
    const auto t0 = now_s();
    const pid_t pid = fork();
    if (pid == 0) {
      dup2(errfd, 2);
      // The bridge must not inherit this peer's LCM socket (LCM opens it without CLOEXEC): an
      // unread group socket still takes a copy of every datagram.
      close_range(3, ~0U, 0);
      setenv("REFLEX_KEYS", keys_path_.c_str(), 1);
      std::vector<char*> av;
      for (const auto& a : args) av.push_back(const_cast<char*>(a.c_str()));
      av.push_back(nullptr);
      execv(av[0], av.data());
      _exit(127);
    }
    int st = 0;
    for (;;) {
      if (spin) {
        for (int i = 0; i < 2000; ++i) lcm_.handleTimeout(0);
      } else {
        lcm_.handleTimeout(5);
      }
      const pid_t w = waitpid(pid, &st, WNOHANG);
      if (w == pid) break;
      if (now_s() - t0 > wall_limit_s) {
        kill(pid, SIGKILL);
        waitpid(pid, &st, 0);
        break;
      }
    }
    while (lcm_.handleTimeout(20) > 0) {
    }
    res_.wall_s = now_s() - t0;
    res_.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    close(errfd);
    std::ifstream f(errpath);
    std::stringstream ss;
    ss << f.rdbuf();
    res_.stderr_text = ss.str();
    unlink(errpath);
    return res_;
  }

  lcm::LCM& lcm() { return lcm_; }

 private:
  static double now_s() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
  }
  void on_joints(const lcm::ReceiveBuffer* rb, const std::string&) {
    reflex::joints_t j;
    if (j.decode(rb->data, 0, rb->data_size) < 0) return;
    const double now = now_s();
    if (res_.first_seq < 0) {
      res_.first_seq = j.seq;
      res_.first_joints_s = now;
    }
    res_.last_seq = j.seq;
    res_.last_joints_s = now;
    if (record) res_.joints_raw.emplace_back(static_cast<const char*>(rb->data), rb->data_size);
    reflex::safety_cmd_t c{};
    c.utime = j.utime;
    c.seq = seq_++;
    c.answers_seq = j.seq;
    c.publish_mono_us = 0;
    c.mode = reflex::safety_cmd_t::RUN;
    c.latched = false;
    for (int i = 0; i < 3; ++i) c.direction[i] = c.distance[i] = 0.0;
    if (!hook || hook(j.seq, c)) {
      service::publish_encoded(lcm_, "REFLEX_SAFETY", c, cmd_buf_);
      ++res_.answered;
    }
    if (after) after(j.seq, lcm_);  // also for samples left unanswered
  }
  void on_imu(const lcm::ReceiveBuffer* rb, const std::string&) {
    if (record) res_.imu_raw.emplace_back(static_cast<const char*>(rb->data), rb->data_size);
  }
  void on_truth(const lcm::ReceiveBuffer* rb, const std::string&) {
    reflex::truth_t t;
    if (t.decode(rb->data, 0, rb->data_size) >= 0) res_.truth.push_back(t);
  }
  void on_status(const lcm::ReceiveBuffer* rb, const std::string&) {
    reflex::status_t s;
    if (s.decode(rb->data, 0, rb->data_size) >= 0) res_.status.push_back(s);
  }
  lcm::LCM lcm_;
  std::string keys_path_;
  std::vector<std::uint8_t> cmd_buf_ = std::vector<std::uint8_t>(1024);
  RunResult res_;
  std::int64_t seq_ = 0;
};

}  // namespace reflex::bridge_test
