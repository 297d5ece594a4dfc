#include "reflex/calib/log_data.h"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <memory>

#include "reflex/imu_t.hpp"
#include "reflex/joints_t.hpp"
#include "reflex/truth_t.hpp"

namespace reflex::calib {

namespace {

template <class S>
void sort_unique(std::vector<S>& v) {
  std::stable_sort(v.begin(), v.end(), [](const S& a, const S& b) { return a.utime < b.utime; });
  v.erase(std::unique(v.begin(), v.end(),
                      [](const S& a, const S& b) { return a.utime == b.utime; }),
          v.end());
}

// Decodes ev into m; false if it does not decode or one of the given 3-vectors (fields of m) is
// not finite.
template <class M>
bool decode(const service::LogEvent& ev, M& m, std::initializer_list<const double*> vecs) {
  if (m.decode(ev.data.data(), 0, static_cast<int>(ev.data.size())) < 0) return false;
  for (const double* v : vecs)
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) return false;
  return true;
}

core::Vec3 vec3(const double* v) { return core::Vec3(v[0], v[1], v[2]); }

// Adds one event of a wanted channel to `out`; other channels are ignored.
void add_event(const service::LogEvent& ev, LogData& out) {
  if (ev.channel == kJointsChannel) {
    reflex::joints_t m;  // not value-initialised: see CMakeLists (strict aliasing)
    if (!decode(ev, m, {m.q_a_rad, m.qd_a_radps, m.tau_m_Nm})) {
      ++out.n_malformed;
      return;
    }
    out.joints.push_back({m.utime, vec3(m.q_a_rad), vec3(m.qd_a_radps), vec3(m.tau_m_Nm)});
  } else if (ev.channel == kImuChannel) {
    reflex::imu_t m;
    if (!decode(ev, m, {m.f_S_mps2, m.omega_S_radps})) {
      ++out.n_malformed;
      return;
    }
    out.imu.push_back({m.utime, vec3(m.f_S_mps2), vec3(m.omega_S_radps)});
  } else if (ev.channel == kTruthChannel) {
    reflex::truth_t m;
    if (!decode(ev, m, {m.x_E, m.xd_E, m.xdd_E, m.tau_m_Nm})) {
      ++out.n_malformed;
      return;
    }
    out.truth.push_back({m.utime, vec3(m.x_E), vec3(m.xd_E), vec3(m.xdd_E), vec3(m.tau_m_Nm)});
  }
}

}  // namespace

std::string for_each_event(const std::string& path, bool allow_truncated,
                           const std::function<void(const service::LogEvent&)>& fn) {
  std::unique_ptr<service::LogReader> file;
  try {
    file = std::make_unique<service::LogReader>(path, allow_truncated);
  } catch (const service::LogError& e) {
    throw CalibError(std::string("cannot open LCM log ") + e.what());
  }
  try {
    service::LogEvent ev;
    while (file->next(ev)) fn(ev);
  } catch (const service::LogError& e) {
    throw CalibError(std::string("bad LCM log ") + e.what() +
                     (allow_truncated ? "" : " (--allow-truncated reads the complete events of a cut log)"));
  }
  return file->truncated();
}

LogData read_log(const std::string& path, bool allow_truncated) {
  LogData out;
  out.path = path;
  out.truncated = for_each_event(path, allow_truncated, [&](const service::LogEvent& ev) {
    ++out.n_events;
    add_event(ev, out);
  });
  sort_unique(out.joints);
  sort_unique(out.imu);
  sort_unique(out.truth);
  return out;
}

void crop_log(LogData& log, double start_s, double duration_s) {
  if (log.joints.empty()) return;
  const std::int64_t t0 = log.joints.front().utime + static_cast<std::int64_t>(start_s * 1e6);
  const std::int64_t t1 = duration_s > 0.0 ? t0 + static_cast<std::int64_t>(duration_s * 1e6)
                                           : INT64_MAX;
  auto keep = [&](auto& v) {
    using S = typename std::decay_t<decltype(v)>::value_type;
    v.erase(std::remove_if(v.begin(), v.end(),
                           [&](const S& s) { return s.utime < t0 || s.utime > t1; }),
            v.end());
  };
  keep(log.joints);
  keep(log.imu);
  keep(log.truth);
}

}  // namespace reflex::calib
