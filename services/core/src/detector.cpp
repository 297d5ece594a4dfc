#include "reflex/core/detector.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

#include "reflex/core/direct_method.h"
#include "reflex/core/thresholds.h"

namespace reflex::core {

std::string mo_method_name(double k) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "mo_k%g", k);
  return buf;
}

bool is_method_name(const std::string& name) {
  if (name == "direct_ekf" || name == "direct_numeric") return true;
  static const std::string kMo = "mo_k";
  if (name.size() <= kMo.size() || name.compare(0, kMo.size(), kMo) != 0) return false;
  const char* s = name.c_str() + kMo.size();
  char* end = nullptr;
  const double k = std::strtod(s, &end);
  if (end == s || *end != '\0' || !(k > 0.0 && k <= kMaxMoGainPerS)) return false;
  return mo_method_name(k) == name;  // the canonical spelling only
}

std::vector<std::string> method_names(const DetectorConfig& cfg) {
  std::vector<std::string> n{"direct_ekf", "direct_numeric"};
  for (double k : cfg.mo_gains_per_s) n.push_back(mo_method_name(k));
  return n;
}

namespace {
[[noreturn]] void bad(const std::string& key, const std::string& expected, const std::string& actual) {
  throw std::invalid_argument("detector config: key '" + key + "': expected " + expected +
                              ", got " + actual);
}
}  // namespace

void validate_detector_config(const DetectorConfig& c) {
  fields::validate(c, "detector config");  // every key's bounds (visit_fields in detector.h)
  // Rules across keys: the bank's names, its primary method and one threshold per method.
  const auto names = method_names(c);
  std::set<std::string> uniq(names.begin(), names.end());
  if (uniq.size() != names.size()) bad("mo_gains_per_s", "distinct gains", "a repeated gain");
  if (!uniq.count(c.primary_method))
    bad("primary_method", "one of the bank's methods (direct_ekf, direct_numeric, mo_k<gain>)",
        "'" + c.primary_method + "'");
  for (const auto& n : names)
    if (!c.thresholds.count(n)) bad("thresholds." + n, "[fx N, fy N, mz Nm]", "missing");
  for (const auto& [n, t] : c.thresholds)
    if (!uniq.count(n)) bad("thresholds." + n, "a method of the bank", "unknown method '" + n + "'");
}

std::string detector_config_yaml(const DetectorConfig& c, const std::string& comment) {
  std::ostringstream os;
  if (!comment.empty()) {
    std::istringstream lines(comment);
    std::string line;
    while (std::getline(lines, line)) os << "# " << line << "\n";
  }
  os << "# reflex-detector configuration (keys: docs/config-reference.md)\n" << fields::to_yaml(c);
  return os.str();
}

namespace {
Model detector_model(const Model& m, const DetectorConfig& c) {
  Model copy = m;
  if (c.coulomb_smoothing_radps > 0.0) {
    DynamicsConfig d = m.dynamics_params();
    d.coulomb_smoothing_radps = c.coulomb_smoothing_radps;
    copy.set_dynamics(d);
  }
  return copy;
}
Vec3 primary_noise(const DetectorConfig& c) {
  validate_detector_config(c);
  return c.isolation.noise_fraction * c.thresholds.at("direct_ekf");
}
}  // namespace

Detector::Detector(const Model& model, const DetectorConfig& cfg)
    : model_(detector_model(model, cfg)),
      cfg_(cfg),
      isolator_(model_, cfg.isolation, primary_noise(cfg)),
      classifier_(cfg.classification) {
  names_ = method_names(cfg_);
  n_methods_ = static_cast<int>(names_.size());
  for (int i = 0; i < n_methods_; ++i) thr_[i] = cfg_.thresholds.at(names_[i]);
  for (std::size_t g = 0; g < cfg_.mo_gains_per_s.size(); ++g)
    mo_[g] = MomentumObserver(cfg_.mo_gains_per_s[g], cfg_.max_dt_s);
  primary_ = method_index(cfg_.primary_method);
  iso_weight_ = primary_noise(cfg_).cwiseInverse();
  reset();
}

int Detector::method_index(const std::string& name) const {
  for (int i = 0; i < n_methods_; ++i)
    if (names_[i] == name) return i;
  return -1;
}

void Detector::reset() {
  for (auto& o : mo_) o.reset();
  in_episode_.fill(false);
  last_exceed_s_.fill(0.0);
  pending_.fill(false);
  classifier_.reset();
  have_time_ = false;
}

DetectorStatus Detector::step(const DetectorInput& in, DetectorOutput& out) {
  out.n_methods = n_methods_;
  out.n_events = 0;
  out.n_detected = 0;
  for (int i = 0; i < n_methods_; ++i) out.m[i].event = out.m[i].detected = false;
  if (have_time_ && in.utime_us <= last_utime_us_) {
    out.status = DetectorStatus::kTimeOrder;
    return out.status;
  }
  const double t_s = 1e-6 * static_cast<double>(in.utime_us);
  const bool finite = in.x_E.allFinite() && in.xd_E.allFinite() && in.xdd_ekf.allFinite() &&
                      in.xdd_numeric.allFinite() && in.tau_m_Nm.allFinite();
  DetectorStatus st = DetectorStatus::kOk;
  if (!in.evaluate) {
    st = DetectorStatus::kNotEvaluated;
  } else if (!finite) {
    st = DetectorStatus::kNonFinite;
  } else if (!model_.kinematics(in.x_E, in.xd_E, ws_)) {
    st = DetectorStatus::kKinematics;
  }
  have_time_ = true;
  last_utime_us_ = in.utime_us;
  if (st != DetectorStatus::kOk) {
    // No estimate this sample: NaN wrenches (downstream fails safe), observers restart.
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (int i = 0; i < n_methods_; ++i) {
      MethodOutput& m = out.m[i];
      m.wrench.setConstant(nan);
      m.threshold = thr_[i];
      // Bad input: every flag set (downstream fails safe); not evaluated: none (no contact).
      m.exceeded.fill(st != DetectorStatus::kNotEvaluated);
      m.axis = st != DetectorStatus::kNotEvaluated ? 0 : -1;
      m.in_episode = in_episode_[i];
    }
    for (auto& o : mo_) o.reset();
    out.status = st;
    return st;
  }

  model_.dynamics(ws_);
  const Vec3 F_m = model_.motor_wrench(ws_, in.tau_m_Nm);
  out.m[kMethodDirectEkf].wrench = direct_wrench(model_, ws_, in.xdd_ekf, in.tau_m_Nm);
  out.m[kMethodDirectNumeric].wrench = direct_wrench(model_, ws_, in.xdd_numeric, in.tau_m_Nm);
  for (int g = 0; g + 2 < n_methods_; ++g) out.m[2 + g].wrench = mo_[g].step(t_s, ws_, F_m);

  const Vec3& Fd = out.m[kMethodDirectEkf].wrench;
  classifier_.push(t_s, Fd.cwiseAbs().cwiseQuotient(thr_[kMethodDirectEkf]).maxCoeff());

  bool any_pending = false;
  for (int i = 0; i < n_methods_; ++i) {
    MethodOutput& m = out.m[i];
    m.threshold = thr_[i];
    m.axis = exceeds(m.wrench, thr_[i], m.exceeded);
    if (m.axis >= 0) {
      if (!in_episode_[i]) {
        m.detected = true;
        ++out.n_detected;
        // Open the event: sample k's data now, isolation over the window.
        MethodOutput& p = pending_out_[i];
        p.event_utime_us = in.utime_us;
        p.event_tag = in.tag;
        p.event_axis = m.axis;
        p.event_wrench = m.wrench;
        p.event_xd_E = in.xd_E;
        p.classification = classifier_.classify(t_s, in.xd_E);
        pending_[i] = true;
        pending_t_s_[i] = t_s;
        pending_best_[i] = -1.0;
      }
      in_episode_[i] = true;
      last_exceed_s_[i] = t_s;
    } else if (in_episode_[i] && t_s - last_exceed_s_[i] >= cfg_.episode_clear_s) {
      in_episode_[i] = false;
    }
    m.in_episode = in_episode_[i];
    any_pending = any_pending || pending_[i];
  }
  if (any_pending) {
    // One isolation of this sample's direct_ekf wrench serves every open event.
    const double strength = iso_weight_.cwiseProduct(Fd).norm();
    bool isolated = false;
    IsolationResult iso;
    for (int i = 0; i < n_methods_; ++i) {
      if (!pending_[i]) continue;
      if (strength > pending_best_[i]) {
        if (!isolated) {
          isolator_.isolate(ws_, Fd, iso);
          isolated = true;
        }
        pending_out_[i].isolation = iso;
        pending_best_[i] = strength;
      }
      if (t_s - pending_t_s_[i] >= cfg_.isolation_delay_s - 1e-9) {
        MethodOutput& m = out.m[i];
        const MethodOutput& p = pending_out_[i];
        m.event = true;
        m.event_utime_us = p.event_utime_us;
        m.event_tag = p.event_tag;
        m.event_axis = p.event_axis;
        m.event_wrench = p.event_wrench;
        m.event_xd_E = p.event_xd_E;
        m.isolation = p.isolation;
        m.classification = p.classification;
        pending_[i] = false;
        ++out.n_events;
      }
    }
  }
  out.status = DetectorStatus::kOk;
  return out.status;
}

}  // namespace reflex::core
