// Benchmarks' CPU placement (bench-transport, bench-bridge): the CPUs this process may use, and
// pinning the calling process to one of them or back to all (children inherit it).
#pragma once

#include <sched.h>

#include <vector>

namespace reflex::bench {

class Affinity {
 public:
  Affinity() {
    sched_getaffinity(0, sizeof all_, &all_);
    for (int c = 0; c < CPU_SETSIZE; ++c)
      if (CPU_ISSET(c, &all_)) cpus_.push_back(c);
  }
  int count() const { return static_cast<int>(cpus_.size()); }
  int first() const { return cpus_.empty() ? -1 : cpus_.front(); }
  int last() const { return cpus_.empty() ? -1 : cpus_.back(); }
  static void pin(int cpu) {
    cpu_set_t one;
    CPU_ZERO(&one);
    CPU_SET(cpu, &one);
    sched_setaffinity(0, sizeof one, &one);
  }
  void restore() const { sched_setaffinity(0, sizeof all_, &all_); }

 private:
  cpu_set_t all_;
  std::vector<int> cpus_;
};

}  // namespace reflex::bench
