// No heap allocation in the master's cycle: global operator new is replaced by a counting one
// (in this test binary only) and read around Master::cycle after start-up, with the drives
// being enabled, enabled, saturated and losing frames. (SOEM is C: its process data path works
// on the context's fixed frame buffers, which this does not see.)
#include <catch2/catch.hpp>

#include "alloc_counter.h"
#include "bus_fixture.h"
#include "master.h"

using namespace reflex::ethercat;

TEST_CASE("counting operator new works (the allocation check can fail)") {
  CHECK(reflex::test::allocations_of_a_new_vector() >= 1);
}

TEST_CASE("Master::cycle allocates nothing: enabling, enabled, saturated, frames dropped") {
  const std::string why = testing::make_bus_namespace();
  if (!why.empty()) { WARN("skipped: " << why); return; }
  const std::string cfg = std::string(REFLEX_SOURCE_DIR) + "/config/hardware/imes_bench.yaml";
  testing::EmulatorProcess emu(std::string(REFLEX_BIN_DIR) + "/reflex-ethercat-emu", cfg, {"--at", "300:drop 2"});
  Master m(load_hardware(cfg));
  m.start("ecm0");
  m.request(DriveRequest::Enable);
  int lost = 0;
  const long before = reflex::test::allocations();
  for (int k = 0; k < 500; ++k) {
    const double tau = k < 250 ? 0.2 : 100.0;
    const JointSample s = m.cycle({tau, tau, tau});
    if (!s.ok) ++lost;
  }
  const long during = reflex::test::allocations() - before;
  CHECK(lost == 2);
  CHECK(during == 0);
}
