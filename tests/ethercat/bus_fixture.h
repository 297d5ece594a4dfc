// A private network namespace with a veth pair (ecm0 master side, ecs0 slave side) and
// reflex-ethercat-emu on ecs0, for the end-to-end test and the benchmark.
#pragma once

#include <sched.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace reflex::ethercat::testing {

// Moves this process into a new network namespace (a user namespace too when not root) and
// makes the veth pair there. Returns the reason when that is not permitted, "" on success.
inline std::string make_bus_namespace() {
  if (unshare(CLONE_NEWNET) != 0) {
    const uid_t uid = getuid();
    const gid_t gid = getgid();
    if (unshare(CLONE_NEWUSER | CLONE_NEWNET) != 0) return std::string("unshare(CLONE_NEWNET): ") + std::strerror(errno);
    std::ofstream("/proc/self/setgroups") << "deny";
    std::ofstream("/proc/self/uid_map") << "0 " << uid << " 1";
    std::ofstream("/proc/self/gid_map") << "0 " << gid << " 1";
  }
  if (std::system("ip link set lo up && ip link add ecm0 type veth peer name ecs0 && "
                  "ip link set ecm0 up && ip link set ecs0 up") != 0)
    return "ip link add ... type veth failed";
  return "";
}

// The emulator as a child process; returns once it listens ("ready"), killed on destruction.
class EmulatorProcess {
 public:
  EmulatorProcess(const std::string& exe, const std::string& config, const std::vector<std::string>& extra) {
    int fds[2];
    if (pipe(fds) != 0) throw std::runtime_error("pipe");
    pid_ = fork();
    if (pid_ < 0) throw std::runtime_error("fork");
    if (pid_ == 0) {
      dup2(fds[1], 1);
      close(fds[0]);
      std::vector<std::string> args = {exe, "--config", config, "--interface", "ecs0"};
      args.insert(args.end(), extra.begin(), extra.end());
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(exe.c_str(), argv.data());
      _exit(127);
    }
    close(fds[1]);
    char buf[8] = {};
    const ssize_t n = read(fds[0], buf, 5);
    close(fds[0]);
    if (n != 5 || std::string(buf, 5) != "ready") throw std::runtime_error(exe + " did not start (no 'ready')");
  }
  ~EmulatorProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      waitpid(pid_, nullptr, 0);
    }
  }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
};

}  // namespace reflex::ethercat::testing
