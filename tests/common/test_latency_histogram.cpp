#include <catch2/catch.hpp>

#include "reflex/service/latency_histogram.h"

using reflex::service::LatencyHistogram;

TEST_CASE("latency histogram: quantiles of a known distribution at bin resolution") {
  LatencyHistogram h(2, 1000);
  REQUIRE(h.quantile_us(0.5) == 0);
  for (int us = 1; us <= 100; ++us) h.record(us);  // uniform 1..100 us
  REQUIRE(h.count() == 100);
  REQUIRE(h.max_us() == 100);
  // 50th value is 50 us: it sits in bin [50, 52), whose upper edge is reported
  CHECK(h.quantile_us(0.5) == 52);
  CHECK(h.quantile_us(0.99) == 100);  // clipped to the observed maximum
  CHECK(h.count_within(50) == 49);    // bins below 50 us hold 1..49
}

TEST_CASE("latency histogram: overflow lands in the last bin, the maximum stays exact") {
  LatencyHistogram h(10, 100);
  for (int i = 0; i < 98; ++i) h.record(5);
  h.record(50000);
  h.record(-3);  // clock step: counted as 0
  CHECK(h.count() == 100);
  CHECK(h.max_us() == 50000);
  CHECK(h.quantile_us(0.5) == 10);
  CHECK(h.quantile_us(1.0) == 50000);
}
