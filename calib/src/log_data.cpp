#include "reflex/calib/log_data.h"

#include <algorithm>

#include <lcm/lcm-cpp.hpp>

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

bool finite3(const double* v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

}  // namespace

LogData read_log(const std::string& path) {
  lcm::LogFile file(path, "r");
  if (!file.good()) throw CalibError("cannot open LCM log '" + path + "'");
  LogData out;
  out.path = path;
  while (const lcm::LogEvent* ev = file.readNextEvent()) {
    ++out.n_events;
    if (ev->channel == kJointsChannel) {
      reflex::joints_t m;  // not value-initialised: see CMakeLists (strict aliasing)
      if (m.decode(ev->data, 0, ev->datalen) < 0 || !finite3(m.q_a_rad) ||
          !finite3(m.qd_a_radps) || !finite3(m.tau_m_Nm)) {
        ++out.n_malformed;
        continue;
      }
      JointSample s;
      s.utime = m.utime;
      for (int j = 0; j < 3; ++j) {
        s.q_a_rad[j] = m.q_a_rad[j];
        s.qd_a_radps[j] = m.qd_a_radps[j];
        s.tau_m_Nm[j] = m.tau_m_Nm[j];
      }
      out.joints.push_back(s);
    } else if (ev->channel == kImuChannel) {
      reflex::imu_t m;
      if (m.decode(ev->data, 0, ev->datalen) < 0 || !finite3(m.f_S_mps2) ||
          !finite3(m.omega_S_radps)) {
        ++out.n_malformed;
        continue;
      }
      ImuSample s;
      s.utime = m.utime;
      for (int j = 0; j < 3; ++j) {
        s.f_S_mps2[j] = m.f_S_mps2[j];
        s.omega_S_radps[j] = m.omega_S_radps[j];
      }
      out.imu.push_back(s);
    } else if (ev->channel == kTruthChannel) {
      reflex::truth_t m;
      if (m.decode(ev->data, 0, ev->datalen) < 0 || !finite3(m.x_E) || !finite3(m.xd_E) ||
          !finite3(m.xdd_E) || !finite3(m.tau_m_Nm)) {
        ++out.n_malformed;
        continue;
      }
      TruthSample s;
      s.utime = m.utime;
      for (int j = 0; j < 3; ++j) {
        s.x[j] = m.x_E[j];
        s.xd[j] = m.xd_E[j];
        s.xdd[j] = m.xdd_E[j];
        s.tau_m_Nm[j] = m.tau_m_Nm[j];
      }
      out.truth.push_back(s);
    }
  }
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
