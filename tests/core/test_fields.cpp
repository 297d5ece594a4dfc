// Config field tables (reflex/core/fields.h): one list of keys drives validation, YAML and the
// key reference; known answers on a small struct, and the shipped structs' tables.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>

#include "reflex/core/detector.h"
#include "reflex/core/fields.h"
#include "reflex/core/safety.h"

namespace {
using namespace reflex::core;
struct Inner {
  std::int64_t n = 3;
};
template <class V>
void visit_fields(V& v, Inner& c) {
  v.field("n", c.n, {"samples", fields::closed(1, 10), "count"});
}
struct Demo {
  double t_s = 0.5;
  std::vector<double> gains{1, 2};
  Vec3 w = Vec3(1, 2, 3);
  SafetyMode mode = SafetyMode::kStop;
  Inner inner{};
};
template <class V>
void visit_fields(V& v, Demo& c) {
  v.field("t_s", c.t_s, {"s", fields::open_closed(0, 10), "a time | with a bar"});
  v.field("gains", c.gains, {"1/s", fields::above(0), "bank", 3});
  v.field("w", c.w, {"N", fields::closed(-5, 5), ""});
  v.choice("mode", c.mode, {{"stop", SafetyMode::kStop}, {"retract", SafetyMode::kRetract}}, {"", {}, "reaction"});
  v.group("inner", "nested", [&](V& g) { visit_fields(g, c.inner); });
}
std::string why(const Demo& d) {
  try {
    fields::validate(d, "demo config");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("fields: numbers are written short and read back exactly", "[fields]") {
  CHECK(fields::number(0.1) == "0.1");
  CHECK(fields::number(1e9) == "1e+09");
  CHECK(fields::number(20) == "20");
  const double third = 1.0 / 3.0;
  CHECK(std::strtod(fields::number(third).c_str(), nullptr) == third);
  CHECK(fields::bounds_text(fields::open_closed(0, 10)) == "(0, 10]");
  CHECK(fields::bounds_text(fields::above(0)) == "> 0");
  CHECK(fields::expected(fields::closed(1, 10), true) == "an integer in [1, 10]");
}

TEST_CASE("fields: the validator names the key path, the bounds and the value", "[fields]") {
  CHECK(why(Demo{}).empty());
  Demo d;
  d.t_s = 11;
  CHECK(why(d) == "demo config: key 't_s': expected a number in (0, 10], got 11");
  d = Demo{};
  d.t_s = std::nan("");
  CHECK(why(d).find("got nan") != std::string::npos);
  d = Demo{};
  d.gains = {1, 2, 3, 4};
  CHECK(why(d) == "demo config: key 'gains': expected at most 3 items, got 4");
  d = Demo{};
  d.gains = {1, -2};
  CHECK(why(d) == "demo config: key 'gains[1]': expected a finite number > 0, got -2");
  d = Demo{};
  d.inner.n = 0;
  CHECK(why(d) == "demo config: key 'inner.n': expected an integer in [1, 10], got 0");
  d = Demo{};
  d.mode = SafetyMode::kRelease;
  CHECK(why(d).find("key 'mode': expected stop | retract") != std::string::npos);
}

TEST_CASE("fields: YAML text and key reference from the same table", "[fields]") {
  CHECK(fields::to_yaml(Demo{}) ==
        "t_s: 0.5  # [s] a time | with a bar\n"
        "gains: [1, 2]  # [1/s] bank\n"
        "w: [1, 2, 3]  # [N]\n"
        "mode: stop  # reaction\n"
        "inner:  # nested\n"
        "  n: 3  # [samples] count\n");
  const std::string ref = fields::reference(Demo{});
  CHECK(ref.find("| `t_s` | s | `0.5` | (0, 10] | a time \\| with a bar |\n") == 0);
  CHECK(ref.find("| `inner.n` | samples | `3` | [1, 10], integer | count |") != std::string::npos);
  CHECK(ref.find("| `mode` |  | `stop` | stop \\| retract | reaction |") != std::string::npos);
}

TEST_CASE("fields: the shipped structs' defaults pass their own tables", "[fields]") {
  CHECK_NOTHROW(validate_detector_config(DetectorConfig{}));
  CHECK_NOTHROW(validate_safety_config(SafetyConfig{}));
  // every key of the detector's table is in its reference, once
  const std::string ref = fields::reference(DetectorConfig{});
  for (const char* k : {"`primary_method`", "`window.max_seq_jump`", "`thresholds`", "`isolation.unknown_cost`",
                        "`classification.speed_weight`"}) {
    INFO(k);
    const auto p = ref.find(k);
    REQUIRE(p != std::string::npos);
    CHECK(ref.find(k, p + 1) == std::string::npos);
  }
}
