#include <catch2/catch.hpp>

#include <cmath>

#include "reflex/core/thresholds.h"

using namespace reflex::core;

TEST_CASE("thresholds: factor times the largest |estimate| per axis and method", "[thresholds]") {
  ThresholdAccumulator acc;
  acc.add("direct_ekf", Vec3(1.0, -3.0, 0.1));
  acc.add("direct_ekf", Vec3(-2.5, 0.5, -0.2));
  acc.add("direct_ekf", Vec3(NAN, 0.0, 0.0));  // rejected
  acc.add("mo_k20", Vec3(4.0, 4.0, 0.4));
  REQUIRE(acc.samples("direct_ekf") == 2);
  REQUIRE(acc.samples("mo_k20") == 1);
  REQUIRE(acc.samples("nope") == 0);
  REQUIRE(acc.rejected() == 1);
  const auto mx = acc.max_abs();
  REQUIRE(mx.at("direct_ekf").isApprox(Vec3(2.5, 3.0, 0.2)));
  const auto thr = acc.thresholds();  // factor 2 by default, as the paper
  REQUIRE(thr.at("direct_ekf").isApprox(Vec3(5.0, 6.0, 0.4)));
  REQUIRE(acc.thresholds(3.0).at("mo_k20").isApprox(Vec3(12.0, 12.0, 1.2)));
}

TEST_CASE("thresholds: each log's start-up is skipped from its own first sample", "[thresholds]") {
  ThresholdAccumulator acc(200000);  // [us] 0.2 s
  acc.begin_log();
  for (std::int64_t u : {5000000, 5100000, 5199999}) REQUIRE_FALSE(acc.use_sample(u));
  REQUIRE(acc.use_sample(5200000));
  acc.add("direct_ekf", Vec3(1, 2, 0.1));
  acc.begin_log();                      // a second log starting at 0
  REQUIRE_FALSE(acc.use_sample(0));
  acc.add("direct_ekf", Vec3(100, 100, 100));  // not called by the reader for a skipped sample
  REQUIRE(acc.use_sample(250000));
  REQUIRE(acc.skipped_samples() == 4);
  ThresholdAccumulator none;            // skip 0: every sample
  none.begin_log();
  REQUIRE(none.use_sample(0));
}

TEST_CASE("thresholds: YAML text of the detector config's thresholds key", "[thresholds]") {
  std::map<std::string, Vec3> t{{"direct_ekf", Vec3(7.5, 7.5, 0.5)}, {"mo_k135", Vec3(29, 29, 2.6)}};
  const std::string y = thresholds_yaml(t, "from log x\nfactor 2");
  REQUIRE(y ==
          "# from log x\n# factor 2\n"
          "thresholds:  # per method [fx N, fy N, mz Nm]; contact when any |component| exceeds\n"
          "  direct_ekf: [7.5, 7.5, 0.5]\n"
          "  mo_k135: [29, 29, 2.6]\n");
  REQUIRE(thresholds_yaml(t, "", 2).rfind("  thresholds:", 0) == 0);
}

TEST_CASE("thresholds: crossing logic, any component strictly above", "[thresholds]") {
  const Vec3 thr(7.5, 7.5, 0.5);
  std::array<bool, 3> ex{};
  REQUIRE(exceeds(Vec3(7.5, -7.5, 0.5), thr, ex) == -1);  // equal is not above
  REQUIRE((!ex[0] && !ex[1] && !ex[2]));
  REQUIRE(exceeds(Vec3(0.0, -7.6, 0.0), thr, ex) == 1);
  REQUIRE((!ex[0] && ex[1] && !ex[2]));
  REQUIRE(exceeds(Vec3(8.0, 0.0, -0.6), thr, ex) == 0);
  REQUIRE((ex[0] && !ex[1] && ex[2]));
  REQUIRE(exceeds(Vec3(0.0, 0.0, 0.51), thr, ex) == 2);
  REQUIRE(exceeds(Vec3(0.0, NAN, 0.0), thr, ex) == 1);  // non-finite fails safe
}
