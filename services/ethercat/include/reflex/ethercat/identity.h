// Start-up check that the bus holds the slaves the hardware config names: the same count, and
// at every configured position the expected vendor id and product code. The master refuses to
// leave INIT otherwise (a wrong drive or a swapped cable must not get torque).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "reflex/ethercat/hardware_config.h"

namespace reflex::ethercat {

struct FoundSlave {
  int position = 0;  // 1-based
  Identity identity;
  std::string name;  // as the slave reports it (SII), may be empty
};

// Empty when everything matches; otherwise one line per problem, e.g.
// "position 2 (drive2): expected vendor 0x0000006a product 0x03000600, found vendor 0x0000006a
//  product 0x03000601 (\"S700\")".
std::vector<std::string> check_identities(const HardwareConfig& cfg, const std::vector<FoundSlave>& found);
std::string hex32(std::uint32_t v);

}  // namespace reflex::ethercat
