// Detection thresholds per method: [fx N, fy N, mz Nm] (paper V-C: twice the largest |estimate|
// of a contact-free run). One implementation shared by `reflex-detector derive-thresholds` and
// `reflex-calib thresholds`. No YAML library here: the writer returns text.
#pragma once

#include <array>
#include <cstddef>
#include <map>
#include <string>

#include "reflex/core/robot_config.h"

namespace reflex::core {

// Collects the largest |estimate| per axis and method over contact-free samples.
class ThresholdAccumulator {
 public:
  // Adds one estimate of `method`. Non-finite estimates are not used (counted in rejected()).
  void add(const std::string& method, const Vec3& wrench);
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
  std::size_t rejected_ = 0;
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
