// Detection thresholds from contact-free LCM logs (paper V-C): the one derivation (issue 17).
// Reads each log's REFLEX_WRENCH into core::ThresholdAccumulator (start-up skip per log,
// non-finite estimates left out, factor x the largest |estimate| per axis) and merges the result
// into a detector config, keeping every other key of that config. `reflex-calib thresholds` is
// the program; the Python suite and campaign call it (reflex_tools.analysis.derive_thresholds).
#pragma once

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "reflex/core/detector.h"
#include "reflex/core/thresholds.h"

namespace reflex::detector {

// A log that thresholds must not come from; what() is "<log>: <what is wrong>". stage: the log
// could not be opened (missing, empty, not an LCM log), broke while read (corrupt, cut), or is
// a complete LCM log without what the derivation needs.
class ThresholdLogError : public std::runtime_error {
 public:
  enum class Stage { kOpen, kRead, kContent };
  ThresholdLogError(const std::string& what, Stage stage = Stage::kContent)
      : std::runtime_error(what), stage(stage) {}
  Stage stage;
};

struct ThresholdLogOptions {
  double factor = 2.0;                       // > 0 (paper: 2)
  double skip_s = core::kThresholdSkipS;     // [s] start-up of each log left out, >= 0
  bool allow_truncated = false;              // a log cut in its last event: its complete events
};

struct ThresholdLogResult {
  std::map<std::string, core::Vec3> max_abs;     // [N, N, Nm] per method
  std::map<std::string, core::Vec3> thresholds;  // factor * max_abs
  std::map<std::string, std::size_t> samples;    // used samples per method
  std::int64_t used = 0;          // REFLEX_WRENCH messages used (after the skip)
  std::int64_t skipped = 0;       // in the start-up skips
  std::int64_t undecodable = 0;   // REFLEX_WRENCH messages that are no wrench_t
  std::size_t non_finite = 0;     // estimates left out
  std::vector<std::string> truncated;  // per log cut in its last event (allow_truncated): the note
};

// logs: one or more paths. Throws ThresholdLogError naming the log: not a complete LCM log
// (service::LogReader's wording), no REFLEX_* channels, no decodable REFLEX_WRENCH, nothing after
// the skip.
ThresholdLogResult derive_thresholds(const std::vector<std::string>& logs, const ThresholdLogOptions& opt);

// base with the derived thresholds of each of its bank's methods (an axis never excited gets
// 1e-6, so the config stays valid); every other key is base's. Throws ThresholdLogError when a
// method of the bank has no samples, std::invalid_argument when the result does not validate.
core::DetectorConfig merge_thresholds(core::DetectorConfig base, const ThresholdLogResult& r,
                                      const std::string& logs_text);

// {"factor":..,"skip_s":..,"used":..,"methods":{"direct_ekf":{"max_abs":[..],"thresholds":[..],
// "samples":N},..}} with round-trip precision (%.17g): what the Python tools read.
std::string threshold_json(const ThresholdLogResult& r, const ThresholdLogOptions& opt);

// "a,b,c" -> {"a", "b", "c"} (empty items dropped).
std::vector<std::string> split_logs(const std::string& list);

}  // namespace reflex::detector
