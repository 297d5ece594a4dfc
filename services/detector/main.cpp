// reflex-detector: contact detection on REFLEX_STATE (direct method eq. 5, MO bank eq. 3),
// publishing REFLEX_WRENCH / REFLEX_CONTACT / REFLEX_STATUS; and the offline mode
//   reflex-detector derive-thresholds --log LOG --out FILE [--factor 2] [--skip-s 0.2]
// that derives the thresholds from a contact-free LCM log's REFLEX_WRENCH (paper V-C).
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <sstream>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "detector_node.h"
#include "detector_yaml.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/core/thresholds.h"
#include "reflex/service/cli.h"
#include "reflex/service/log_reader.h"
#include "reflex/service/run_loop.h"

namespace {

const char* kProg = "reflex-detector";

double parse_double(const std::string& flag, const std::string& v) {
  char* end = nullptr;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || end == v.c_str() || *end != '\0') {
    std::cerr << kProg << ": flag --" << flag << ": expected a number, got '" << v << "'\n";
    std::exit(2);
  }
  return d;
}

int derive_thresholds(const reflex::service::CommonFlags& f, const std::string& config_path) {
  using namespace reflex;
  const std::string log = service::flag_value(f, "log");
  const std::string out = service::flag_value(f, "out");
  const double factor = parse_double("factor", service::flag_value(f, "factor", "2"));
  const double skip_s = parse_double("skip-s", service::flag_value(f, "skip-s", "0.2"));
  if (log.empty() || out.empty()) {
    std::cerr << kProg << ": derive-thresholds needs --log LOG and --out FILE\n";
    return 2;
  }
  if (!(factor > 0.0) || !(skip_s >= 0.0)) {
    std::cerr << kProg << ": --factor must be > 0 and --skip-s >= 0\n";
    return 2;
  }
  core::DetectorConfig cfg;
  try {
    cfg = detector::load_detector_config(config_path, f.sets);
  } catch (const config::ConfigError& e) {
    std::cerr << kProg << ": config error: " << e.what() << "\n";
    return 2;
  }
  // --log A,B,C: several contact-free logs (e.g. seeds) into one accumulator.
  std::vector<std::string> logs;
  {
    std::stringstream ss(log);
    std::string item;
    while (std::getline(ss, item, ',')) if (!item.empty()) logs.push_back(item);
  }
  core::ThresholdAccumulator acc;
  std::int64_t n_msgs = 0, n_bad = 0, n_skipped = 0;
  // Each log must be a complete LCM log (service::LogReader checks every length against the file
  // size: lcm::LogFile dies on a lying one and reads a cut file as a shorter good one) with
  // REFLEX_WRENCH estimates after --skip-s; thresholds are never derived from anything less.
  // A bad log exits 2 with the file and what is wrong, and nothing is written.
  for (const std::string& path : logs) {
    std::map<std::string, std::int64_t> channels;  // events per channel
    std::int64_t wrench_ok = 0, wrench_bad = 0, used = 0;
    try {
      service::LogReader lf(path);
      service::LogEvent ev;
      std::int64_t first_utime = -1;
      while (lf.next(ev)) {
        ++channels[ev.channel];
        if (ev.channel != service::channel::kWrench) continue;
        reflex::wrench_t w;
        bool ok = false;
        try {
          ok = w.decode(ev.data.data(), 0, static_cast<int>(ev.data.size())) >= 0;
        } catch (...) {
          ok = false;
        }
        if (!ok) {
          ++wrench_bad;
          continue;
        }
        ++wrench_ok;
        if (first_utime < 0) first_utime = w.utime;
        if (static_cast<double>(w.utime - first_utime) < skip_s * 1e6) {
          ++n_skipped;
          continue;
        }
        ++used;
        for (const auto& e : w.methods)
          acc.add(e.method, core::Vec3(e.wrench[0], e.wrench[1], e.wrench[2]));
      }
    } catch (const service::LogError& e) {
      std::cerr << kProg << ": derive-thresholds: " << e.what() << "\n";
      return 2;
    }
    std::string ours, others;
    std::int64_t n_other = 0;
    for (const auto& [ch, n] : channels) {
      const bool reflex_ch = ch.rfind("REFLEX_", 0) == 0;
      std::string& list = reflex_ch ? ours : others;
      if (!reflex_ch) n_other += n;
      list += (list.empty() ? "" : ", ") + ch + (reflex_ch ? "" : " (" + std::to_string(n) + ")");
    }
    std::string why;
    if (ours.empty())
      why = "no REFLEX_* channels (a valid LCM log of " + std::to_string(n_other) + " events on " +
            std::to_string(channels.size()) + " other channel(s): " + others + "): not a reflex recording";
    else if (wrench_ok == 0 && wrench_bad > 0)
      why = "channel REFLEX_WRENCH has " + std::to_string(wrench_bad) +
            " message(s) but none decodes as its reflex type (foreign or other version)";
    else if (wrench_ok == 0)
      why = "lacks channel REFLEX_WRENCH (has: " + ours + "), needed for deriving thresholds";
    else if (used == 0) {
      std::ostringstream os;
      os << "no REFLEX_WRENCH estimates after the first " << skip_s
         << " s of sample time to derive thresholds from";
      why = os.str();
    }
    if (!why.empty()) {
      std::cerr << kProg << ": derive-thresholds: " << path << ": " << why << "\n";
      return 2;
    }
    n_msgs += used;
    n_bad += wrench_bad;
  }
  const auto names = core::method_names(cfg);
  const auto thr = acc.thresholds(factor);
  const auto mx = acc.max_abs();
  std::ostringstream note;
  note << "thresholds derived by `reflex-detector derive-thresholds` from " << log << "\n"
       << "(" << n_msgs << " REFLEX_WRENCH samples after skipping the first " << skip_s
       << " s of each log; factor " << factor << " times the largest |estimate| per axis, paper V-C)";
  std::printf("%-16s %12s %12s %12s   %10s %10s %10s\n", "method", "max|fx| N", "max|fy| N",
              "max|mz| Nm", "thr fx", "thr fy", "thr mz");
  for (const auto& n : names) {
    auto it = thr.find(n);
    if (it == thr.end() || acc.samples(n) == 0) {
      std::cerr << kProg << ": derive-thresholds: method '" << n << "' has no samples in " << log
                << "\n";
      return 2;
    }
    core::Vec3 t = it->second;
    for (int a = 0; a < 3; ++a)
      if (!(t[a] > 1e-6)) t[a] = 1e-6;  // keep the config valid on an axis never excited
    cfg.thresholds[n] = t;
    const core::Vec3& m = mx.at(n);
    std::printf("%-16s %12.4g %12.4g %12.4g   %10.4g %10.4g %10.4g\n", n.c_str(), m[0], m[1], m[2],
                t[0], t[1], t[2]);
  }
  if (n_bad || acc.rejected())
    std::printf("ignored: %lld undecodable messages, %zu non-finite estimates\n",
                static_cast<long long>(n_bad), acc.rejected());
  try {
    core::validate_detector_config(cfg);
    config::write_file_atomic(out, core::detector_config_yaml(cfg, note.str()));
  } catch (const std::exception& e) {
    std::cerr << kProg << ": " << e.what() << "\n";
    return 1;
  }
  std::printf("wrote %s\n", out.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace reflex;
  service::CommonFlags f = service::parse_flags(
      argc, argv, kProg,
      "Contact detection for the planar 3-RRR (paper eqs. 3 and 5): subscribes REFLEX_STATE and\n"
      "REFLEX_STATUS; publishes REFLEX_WRENCH (every method, every sample), REFLEX_CONTACT (first\n"
      "exceeding sample per method and contact episode, with isolation and class) and\n"
      "REFLEX_STATUS (service \"detector\"). Config errors exit 2.\n\n"
      "Sub-command:\n"
      "  derive-thresholds --log LOG --out FILE [--factor 2] [--skip-s 0.2]\n"
      "      thresholds = factor * max |estimate| per axis of each method in a contact-free log's\n"
      "      REFLEX_WRENCH; writes a complete detector config (the --config one with new thresholds).\n"
      "Defaults: --robot config/robots/imes_bench.yaml, --config config/detector.yaml.",
      {{"log", "LOG[,LOG..]", "derive-thresholds: contact-free LCM log(s) to read"},
       {"out", "FILE", "derive-thresholds: detector config to write"},
       {"factor", "F", "derive-thresholds: safety factor (default 2)"},
       {"skip-s", "S", "derive-thresholds: ignore the first S s of sample time (default 0.2)"},
       service::kConfigReferenceFlag},
      /*sub_commands=*/true);
  service::maybe_print_config_reference(f, core::fields::reference(core::DetectorConfig{}));
  const std::string sub = service::flag_value(f, "");
  const std::string config_path = service::resolve_or(f.config_path, "config/detector.yaml", REFLEX_SOURCE_DIR);
  if (sub == "derive-thresholds") return derive_thresholds(f, config_path);
  if (!sub.empty()) {
    std::cerr << kProg << ": unknown sub-command '" << sub << "' (see --help)\n";
    return 2;
  }

  const core::Model model(
      service::load_or_exit(kProg, [&] { return service::model_robot_from_flag(f.robot_path, REFLEX_SOURCE_DIR); }));
  const core::DetectorConfig cfg = service::load_or_exit(
      kProg, [&] { return detector::detector_config_from_flags(f.config_path, f.sets, REFLEX_SOURCE_DIR); });
  auto lcm = service::make_lcm(f, kProg, service::Source::kDetector);
  detector::DetectorNode node(*lcm, model, cfg);
  std::cerr << kProg << ": " << service::channel_filter_note(*lcm) << "\n";
  service::install_signal_handlers();
  const service::LoopOptions loop{kProg, service::mono_us(), f.max_runtime_s};
  node.status().publish();
  if (service::run_loop(*lcm, node.status(), loop, [](std::int64_t) { return std::int64_t{10000}; },
                        [&](std::int64_t now, std::int64_t) { node.tick(now); }) ==
      service::LoopEnd::kLcmError) {
    node.status().set_state(reflex::status_t::FAULT, "LCM error");
    node.status().publish();
    return cli::kUnavailable;
  }
  node.status().set_state(reflex::status_t::STOPPED, "stopped");
  node.status().publish();
  return 0;
}
