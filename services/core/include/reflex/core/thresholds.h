// Detection thresholds per method: [fx N, fy N, mz Nm] (paper V-C: twice the largest |estimate|
// of a contact-free run). The one implementation (issue 17): `reflex-calib thresholds` reads the
// logs into it, and the Python suite / campaign call that program. No YAML library here: the
// writer returns text.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <string>

#include "reflex/core/robot_config.h"

namespace reflex::core {

// [s] start-up left out of each contact-free log by default (filters settling at rest).
constexpr double kThresholdSkipS = 0.2;

// Collects the largest |estimate| per axis and method over contact-free samples.
class ThresholdAccumulator {
 public:
  // skip_us [us] >= 0: of each log, the samples within skip_us of sample time of its first
  // sample are left out (start-up; begin_log() starts a log).
  explicit ThresholdAccumulator(std::int64_t skip_us = 0) : skip_us_(skip_us < 0 ? 0 : skip_us) {}
  // Adds one estimate of `method`. Non-finite estimates are not used (counted in rejected()).
  void add(const std::string& method, const Vec3& wrench);
  // The next sample starts a new log (its own start-up skip).
  void begin_log() { log_start_set_ = false; }
  // Whether the sample at sample time utime_us [us] is past the current log's start-up skip (the
  // first sample of a log sets its start). Call once per sample, then add() its estimates.
  bool use_sample(std::int64_t utime_us);
  std::size_t skipped_samples() const { return skipped_; }
  // Largest |wrench| per axis seen for each method [N, N, Nm].
  std::map<std::string, Vec3> max_abs() const;
  // max_abs() * factor (factor > 0; the paper uses 2). Axes never excited (max 0) stay 0.
  std::map<std::string, Vec3> thresholds(double factor = 2.0) const;
  // Accepted samples of a method (0 if unknown) / all non-finite samples rejected.
  std::size_t samples(const std::string& method) const;
  std::size_t rejected() const { return rejected_; }

 private:
  struct Entry {
    Vec3 max_abs = Vec3::Zero();
    std::size_t n = 0;
  };
  std::map<std::string, Entry> entries_;
  std::size_t rejected_ = 0, skipped_ = 0;
  std::int64_t skip_us_ = 0, log_start_us_ = 0;
  bool log_start_set_ = false;
};

// YAML text of the detector config's `thresholds:` key, e.g.
//   thresholds:
//     direct_ekf: [7.5, 7.5, 0.5]   # [fx N, fy N, mz Nm]
// `comment` (may be empty, may contain newlines) is written as '# ' lines above the key.
// Numbers use enough digits to round-trip. indent: spaces before `thresholds:`.
std::string thresholds_yaml(const std::map<std::string, Vec3>& thresholds,
                            const std::string& comment = "", int indent = 0);

// Crossing logic (paper: contact when any component exceeds its threshold).
// exceeded[i] = |wrench[i]| > threshold[i]. Returns the first exceeding axis (0 fx, 1 fy, 2 mz)
// or -1. A non-finite component counts as exceeded (fail safe). No allocation.
int exceeds(const Vec3& wrench, const Vec3& threshold, std::array<bool, 3>& exceeded);

}  // namespace reflex::core
