// bench-inproc: the real-time factor (sample time / wall time) of whole inproc runs (the four
// nodes on memq://, lockstep, one thread) per shipped contact scenario and contact_free_rectangle,
// with the LCM log written (as a campaign runs) and without, and the per-sample cost per channel
// (the handlers of its subscribers) and of the bridge's own sample. Goal >= 50x on one core.
//   bench-inproc [--scenario NAME ...]   (the old form, bare names, is still taken)
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "inproc.h"
#include "reflex/config/yaml_reader.h"
#include "reflex/service/cli.h"

namespace {

reflex::inproc::Result one(const std::string& name, const std::string& log) {
  reflex::inproc::Files f;
  f.scenario = std::string(REFLEX_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml";
  f.estimator_sets = {"service.input_timeout_ms=5000"};  // as `reflex scenario run` in lockstep
  f.log_path = log;
  return reflex::inproc::run(reflex::inproc::load_options(f, REFLEX_SOURCE_DIR));
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> names;
  auto take = [&](const std::string& v) { names.push_back(v); };
  reflex::cli::Parser(
      "bench-inproc",
      "The real-time factor (sample time / wall time) of whole inproc runs: the four nodes on\n"
      "memq://, lockstep, one thread, no network; per scenario with the LCM log written (as a\n"
      "campaign runs) and without, the CPU-time factor and us per sample, then the per-sample cost of\n"
      "each channel's handlers and of the bridge's own sample. Goal >= 50x on one core.")
      .custom("scenario", "NAME", "a scenario of config/scenarios, repeatable (default: the 4 contact ones + contact_free_rectangle)", take)
      .positional("[NAME ...]", take)  // the old form
      .parse_or_exit(argc, argv);
  if (names.empty())
    names = {"platform_collision", "link1_collision", "link2_collision", "chain_clamping", "contact_free_rectangle"};
  char dir[] = "/tmp/bench-inproc.XXXXXX";
  if (!mkdtemp(dir)) {
    std::perror("bench-inproc: mkdtemp");
    return 2;
  }
  const std::string log = std::string(dir) + "/run.lcmlog";
  // RTF: sample time / wall time; RTF cpu: sample time / the process's CPU time over the run loop
  // (what one core gives when the machine is shared); us/sample: CPU per sample.
  std::printf("%-24s %8s %8s %8s %10s %10s %10s\n", "scenario", "samples", "wall s", "RTF", "RTF nolog",
              "RTF cpu", "us/sample");
  std::vector<reflex::inproc::Result> logged;
  try {
    for (const auto& n : names) {
      const reflex::inproc::Result a = one(n, log);
      const reflex::inproc::Result b = one(n, "");
      if (!a.log_complete) std::fprintf(stderr, "bench-inproc: %s: log: %s\n", n.c_str(), a.log_error.c_str());
      std::printf("%-24s %8lld %8.3f %8.1f %10.1f %10.1f %10.2f\n", n.c_str(), static_cast<long long>(a.samples),
                  a.wall_s, a.realtime_factor(), b.realtime_factor(), a.sample_s / a.cpu_s,
                  1e6 * a.cpu_s / static_cast<double>(a.samples));
      std::fflush(stdout);
      logged.push_back(a);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench-inproc: %s\n", e.what());
    return 2;
  }
  unlink(log.c_str());
  rmdir(dir);
  // Cost split per sample (logged runs): each channel's handlers (recording included) and the
  // bridge's own sample (controller, MuJoCo substeps, sensor models, encoding, LCM queue).
  std::printf("\nper-sample cost [us wall] (with the log): handlers of each channel's subscribers\n");
  std::printf("%-24s", "scenario");
  const std::vector<std::pair<const char*, const char*>> cols = {
      {"REFLEX_IMU", "IMU:est"}, {"REFLEX_JOINTS", "JOINTS:est+saf"}, {"REFLEX_STATE", "STATE:det+saf"},
      {"REFLEX_WRENCH", "WRENCH:saf"}, {"REFLEX_SAFETY", "SAFETY:bridge"}, {"REFLEX_TRUTH", "TRUTH:-"},
      {"REFLEX_STATUS", "STATUS:det+saf"}, {"REFLEX_CONTACT", "CONTACT:saf"}};
  for (const auto& c : cols) std::printf(" %14s", c.second);
  std::printf(" %14s\n", "bridge own");
  for (std::size_t i = 0; i < names.size(); ++i) {
    std::printf("%-24s", names[i].c_str());
    for (const auto& c : cols) {
      double v = 0.0;
      for (const auto& cc : logged[i].channels)
        if (cc.channel == c.first) v = logged[i].per_sample_us(cc);
      std::printf(" %14.2f", v);
    }
    std::printf(" %14.2f\n", logged[i].bridge_own_us());
  }
  return 0;
}
