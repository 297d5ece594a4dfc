#include "reflex/core/thresholds.h"

#include <cmath>
#include <cstdio>
#include <sstream>

namespace reflex::core {

void ThresholdAccumulator::add(const std::string& method, const Vec3& wrench) {
  if (!wrench.allFinite()) {
    ++rejected_;
    return;
  }
  Entry& e = entries_[method];
  e.max_abs = e.max_abs.cwiseMax(wrench.cwiseAbs());
  ++e.n;
}

bool ThresholdAccumulator::use_sample(std::int64_t utime_us) {
  if (!log_start_set_) {
    log_start_set_ = true;
    log_start_us_ = utime_us;
  }
  if (utime_us - log_start_us_ < skip_us_) {
    ++skipped_;
    return false;
  }
  return true;
}

std::map<std::string, Vec3> ThresholdAccumulator::max_abs() const {
  std::map<std::string, Vec3> out;
  for (const auto& [name, e] : entries_) out[name] = e.max_abs;
  return out;
}

std::map<std::string, Vec3> ThresholdAccumulator::thresholds(double factor) const {
  std::map<std::string, Vec3> out;
  for (const auto& [name, e] : entries_) out[name] = factor * e.max_abs;
  return out;
}

std::size_t ThresholdAccumulator::samples(const std::string& method) const {
  auto it = entries_.find(method);
  return it == entries_.end() ? 0 : it->second.n;
}

static std::string fmt(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string thresholds_yaml(const std::map<std::string, Vec3>& thresholds,
                            const std::string& comment, int indent) {
  const std::string pad(static_cast<std::size_t>(indent < 0 ? 0 : indent), ' ');
  std::ostringstream os;
  if (!comment.empty()) {
    std::istringstream lines(comment);
    std::string line;
    while (std::getline(lines, line)) os << pad << "# " << line << "\n";
  }
  os << pad << "thresholds:  # per method [fx N, fy N, mz Nm]; contact when any |component| exceeds\n";
  for (const auto& [name, t] : thresholds)
    os << pad << "  " << name << ": [" << fmt(t[0]) << ", " << fmt(t[1]) << ", " << fmt(t[2])
       << "]\n";
  return os.str();
}

int exceeds(const Vec3& wrench, const Vec3& threshold, std::array<bool, 3>& exceeded) {
  int first = -1;
  for (int i = 0; i < 3; ++i) {
    const double w = wrench[i];
    // !(|w| <= t) is also true for NaN: a broken estimate must never read as "no contact".
    exceeded[i] = !(std::abs(w) <= threshold[i]);
    if (exceeded[i] && first < 0) first = i;
  }
  return first;
}

}  // namespace reflex::core
