// The strict YAML reader's file handling and range helpers: a directory, a missing file, a
// device or a FIFO is a ConfigError naming the path (yaml-cpp alone aborts on a directory).
#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <string>
#include <vector>

#include "reflex/config/yaml_reader.h"

using namespace reflex;

TEST_CASE("load_file refuses what is not a regular YAML file, naming it", "[config]") {
  const std::string dir = std::string(REFLEX_SOURCE_DIR) + "/config";
  CHECK_THROWS_WITH(config::load_file(dir), dir + ": cannot open file: is a directory, not a YAML file");
  CHECK_THROWS_WITH(config::load_file("/nonexistent/x.yaml"),
                    "/nonexistent/x.yaml: cannot open file: no such file");
  CHECK_THROWS_WITH(config::load_file("/dev/null"), "/dev/null: cannot open file: not a regular file");
  const std::string fifo = "/tmp/reflex_test_fifo_" + std::to_string(::getpid());
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);  // opening it would block forever
  CHECK_THROWS_WITH(config::load_file(fifo), Catch::Contains("not a regular file"));
  std::remove(fifo.c_str());
  CHECK_THROWS_WITH(config::load_file(""), Catch::Contains("no file name given"));
  // a service config path that is a directory
  CHECK_THROWS_WITH(config::load_service_config(dir, {}), Catch::StartsWith(dir + ": cannot open file"));
  CHECK_NOTHROW(config::load_file(dir + "/safety.yaml"));
}

TEST_CASE("check_each names the element outside its range", "[config]") {
  YAML::Node n = YAML::Load("v: [0.5, 3.0, -1.0]");
  config::Reader r(n, "f.yaml");
  std::vector<double> v;
  r.get("v", v);
  CHECK_NOTHROW(r.check_each("v", v, -1.0, 3.0));
  CHECK_THROWS_WITH(r.check_each("v", v, 0.0, 3.0),
                    "f.yaml: key 'v[2]': expected a value in [0, 3], got -1");
}
