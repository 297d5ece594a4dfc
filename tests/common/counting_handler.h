// An LCM handler that counts what it is handed (the runtime and channel-filter tests).
#pragma once

#include <string>

#include <lcm/lcm-cpp.hpp>

namespace reflex::test {

struct CountingHandler {
  int* n;
  void on(const lcm::ReceiveBuffer*, const std::string&) { ++*n; }
};

}  // namespace reflex::test
