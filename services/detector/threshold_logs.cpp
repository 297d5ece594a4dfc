#include "threshold_logs.h"

#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>

#include "reflex/service/log_reader.h"
#include "reflex/service/runtime.h"
#include "reflex/wrench_t.hpp"

namespace reflex::detector {

std::vector<std::string> split_logs(const std::string& list) {
  std::vector<std::string> out;
  std::stringstream ss(list);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

ThresholdLogResult derive_thresholds(const std::vector<std::string>& logs, const ThresholdLogOptions& opt) {
  ThresholdLogResult r;
  core::ThresholdAccumulator acc(static_cast<std::int64_t>(std::llround(opt.skip_s * 1e6)));
  if (logs.empty()) throw ThresholdLogError("no log given");
  for (const std::string& path : logs) {
    std::map<std::string, std::int64_t> channels;  // events per channel
    std::int64_t wrench_ok = 0, wrench_bad = 0, used = 0;
    acc.begin_log();
    std::unique_ptr<service::LogReader> file;
    try {
      file = std::make_unique<service::LogReader>(path, opt.allow_truncated);
    } catch (const service::LogError& e) {
      throw ThresholdLogError(e.what(), ThresholdLogError::Stage::kOpen);  // names the file
    }
    try {
      service::LogReader& lf = *file;
      service::LogEvent ev;
      reflex::wrench_t w;
      while (lf.next(ev)) {
        ++channels[ev.channel];
        if (ev.channel != service::channel::kWrench) continue;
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
        if (!acc.use_sample(w.utime)) continue;
        ++used;
        for (const auto& e : w.methods)
          acc.add(e.method, core::Vec3(e.wrench[0], e.wrench[1], e.wrench[2]));
      }
      if (!lf.truncated().empty()) r.truncated.push_back(lf.truncated());
    } catch (const service::LogError& e) {
      throw ThresholdLogError(e.what(), ThresholdLogError::Stage::kRead);  // names the file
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
      os << "no REFLEX_WRENCH estimates after the first " << opt.skip_s
         << " s of sample time to derive thresholds from";
      why = os.str();
    }
    if (!why.empty()) throw ThresholdLogError(path + ": " + why);
    r.used += used;
    r.undecodable += wrench_bad;
  }
  r.skipped = static_cast<std::int64_t>(acc.skipped_samples());
  r.non_finite = acc.rejected();
  r.max_abs = acc.max_abs();
  r.thresholds = acc.thresholds(opt.factor);
  for (const auto& [name, v] : r.max_abs) {
    (void)v;
    r.samples[name] = acc.samples(name);
  }
  return r;
}

core::DetectorConfig merge_thresholds(core::DetectorConfig base, const ThresholdLogResult& r,
                                      const std::string& logs_text) {
  for (const auto& n : core::method_names(base)) {
    auto it = r.thresholds.find(n);
    auto ns = r.samples.find(n);
    if (it == r.thresholds.end() || ns == r.samples.end() || ns->second == 0)
      throw ThresholdLogError(logs_text + ": method '" + n +
                              "' of the detector config's bank has no finite estimates to derive its threshold from");
    core::Vec3 t = it->second;
    for (int a = 0; a < 3; ++a)
      if (!(t[a] > 1e-6)) t[a] = 1e-6;  // keep the config valid on an axis never excited
    base.thresholds[n] = t;
  }
  core::validate_detector_config(base);
  return base;
}

namespace {
std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}
std::string vec(const core::Vec3& v) { return "[" + num(v[0]) + ", " + num(v[1]) + ", " + num(v[2]) + "]"; }
std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}
}  // namespace

std::string threshold_json(const ThresholdLogResult& r, const ThresholdLogOptions& opt) {
  std::ostringstream os;
  os << "{\"factor\": " << num(opt.factor) << ", \"skip_s\": " << num(opt.skip_s) << ", \"used\": " << r.used
     << ", \"skipped\": " << r.skipped << ", \"undecodable\": " << r.undecodable
     << ", \"non_finite\": " << r.non_finite << ", \"methods\": {";
  bool first = true;
  for (const auto& [name, m] : r.max_abs) {
    os << (first ? "" : ", ") << quoted(name) << ": {\"max_abs\": " << vec(m)
       << ", \"thresholds\": " << vec(r.thresholds.at(name)) << ", \"samples\": " << r.samples.at(name) << "}";
    first = false;
  }
  os << "}}\n";
  return os.str();
}

}  // namespace reflex::detector
