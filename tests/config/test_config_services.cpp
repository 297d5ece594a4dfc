// Every service stops start-up on a bad config with exit 2 and one message naming the file, the
// key, what was expected and what was found (issue 19, finding 10): a directory as --config
// aborted with SIGABRT before, a typo in the safety's upstream_services or primary_method, an
// empty upstream_services and episode_clear_s: 1e300 were accepted.
#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace {

const std::string kRepo = REFLEX_SOURCE_DIR;
const std::string kBin = REFLEX_BIN_DIR;

struct Result {
  int status = -1;  // exit status, or 128 + signal
  std::string out;  // stdout and stderr
};

// Runs a service (memq:// so a config that passes never touches the network; timeout so that it
// cannot hang the test) and collects its exit status and output.
Result run(const std::string& service, const std::string& args) {
  const std::string cmd = "timeout 10 " + kBin + "/reflex-" + service +
                          " --lcm-url memq:// " + args + " 2>&1";
  Result r;
  FILE* p = ::popen(cmd.c_str(), "r");
  REQUIRE(p);
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) r.out += buf.data();
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  return r;
}

void refused(const Result& r, std::initializer_list<std::string> parts) {
  INFO(r.out);
  CHECK(r.status == 2);
  for (const auto& s : parts) CHECK(r.out.find(s) != std::string::npos);
  // one line
  CHECK(r.out.find('\n') == r.out.size() - 1);
}

}  // namespace

TEST_CASE("services: a directory as --config / --scenario / --robot is a config error, exit 2",
          "[config][service]") {
  const std::string dir = kRepo + "/config";
  for (const char* svc : {"estimator", "detector", "safety"}) {
    INFO(svc);
    refused(run(svc, "--config " + dir),
            {std::string("reflex-") + svc + ": config error: ", dir + ": cannot open file: is a directory"});
  }
  refused(run("bridge", "--scenario " + dir), {"reflex-bridge: config error: ", dir + ": cannot open file"});
  refused(run("estimator", "--robot " + dir), {dir + ": cannot open file: is a directory"});
  refused(run("safety", "--config " + dir + "/nope.yaml"), {dir + "/nope.yaml: cannot open file: no such file"});
}

TEST_CASE("services: safety upstream_services and primary_method, detector episode_clear_s",
          "[config][service]") {
  const std::string safety = kRepo + "/config/safety.yaml";
  refused(run("safety", "--config " + safety + " --set 'upstream_services=[bridge, estimtor, detector]'"),
          {safety + ": safety config: key 'upstream_services[1]': expected one of bridge, estimator, "
                    "detector, got 'estimtor'"});
  refused(run("safety", "--config " + safety + " --set 'upstream_services=[]'"),
          {safety, "key 'upstream_services'", "an empty list"});
  // The key moved to the detector (issue 17: one place names the primary method): refused with
  // where it went, never silently ignored.
  refused(run("safety", "--config " + safety + " --set primary_method=direct_ekff"),
          {safety, "key 'primary_method' was removed", "the detector names its primary method",
           "got 'direct_ekff'"});
  const std::string det = kRepo + "/config/detector.yaml";
  refused(run("detector", "--config " + det + " --set episode_clear_s=1e300"),
          {det, "key 'episode_clear_s'", "(0, 10]", "got 1e+300"});
  const std::string est = kRepo + "/config/estimator.yaml";
  refused(run("estimator", "--config " + est + " --set service.input_timeout_ms=1e300"),
          {"reflex-estimator: config error: ", est, "key 'service.input_timeout_ms'"});
  const std::string scen = kRepo + "/config/scenarios/platform_collision.yaml";
  refused(run("bridge", "--scenario " + scen + " --set watchdog_ms=1e300"),
          {scen, "key 'watchdog_ms'", "[1, 10000]"});
}
