#include "estimator_yaml.h"

namespace reflex::estimator {

namespace {
// [SI^2] largest variance accepted (q_acc's default is 1e5 (m/s^2)^2); P stays well conditioned.
constexpr double kMaxVariance = 1e10;

void positive3(config::Reader& r, const std::string& key, const core::Vec3& v, bool strict) {
  for (int i = 0; i < 3; ++i) {
    if (strict) r.check_positive(key, v[i]);
    else r.check_nonnegative(key, v[i]);
  }
  r.check_each(key, v, 0.0, kMaxVariance);
}
}  // namespace

ServiceConfig read_estimator_config(config::Reader& r) {
  ServiceConfig c;
  core::EstimatorConfig& e = c.est;
  {
    config::Reader k = r.child("ekf");
    core::EkfConfig& f = e.ekf;
    std::string kind = core::filter_kind_name(f.kind);
    k.get("kind", kind);
    k.check_one_of("kind", kind, {"ekf", "ukf"});
    core::parse_filter_kind(kind, f.kind);
    k.get_range("sample_time_s", f.sample_time_s, 1e-5, 1.0);
    k.get_positive("p0", f.p0);
    k.check_range("p0", f.p0, 0.0, kMaxVariance);
    k.get("q_pose", f.q_pose);
    positive3(k, "q_pose", f.q_pose, false);
    k.get("q_vel", f.q_vel);
    positive3(k, "q_vel", f.q_vel, false);
    k.get("q_acc", f.q_acc);
    positive3(k, "q_acc", f.q_acc, false);
    k.get("r_pose", f.r_pose);
    positive3(k, "r_pose", f.r_pose, true);
    k.get("r_gyro", f.r_gyro);
    positive3(k, "r_gyro", f.r_gyro, true);
    k.get("r_acc", f.r_acc);
    positive3(k, "r_acc", f.r_acc, true);
    k.get("bias_states", f.bias_states);
    k.get_positive("p0_bias_acc", f.p0_bias_acc);
    k.check_range("p0_bias_acc", f.p0_bias_acc, 0.0, 1e3);
    k.get_positive("p0_bias_gyro", f.p0_bias_gyro);
    k.check_range("p0_bias_gyro", f.p0_bias_gyro, 0.0, 1e3);
    k.get_range("q_bias_acc", f.q_bias_acc, 0.0, 1.0);
    k.get_range("q_bias_gyro", f.q_bias_gyro, 0.0, 1.0);
    k.get("joseph_form", f.joseph_form);
    k.get_range("ukf_alpha", f.ukf_alpha, 1e-4, 1.0);
    k.get_range("ukf_beta", f.ukf_beta, 0.0, 10.0);
    k.get_range("ukf_kappa", f.ukf_kappa, 0.0, 100.0);
    k.get_range("observability_period", f.observability_period, 1, 1e6);
    k.get_range("observability_tol", f.observability_tol, 1e-300, 1.0);
    k.finish();
  }
  {
    config::Reader k = r.child("numeric");
    k.get("cutoff_hz", e.numeric.cutoff_hz);
    k.check_range("cutoff_hz", e.numeric.cutoff_hz, 1e-3, 0.49 / e.ekf.sample_time_s);
    e.numeric.sample_time_s = e.ekf.sample_time_s;
    k.finish();
  }
  {
    config::Reader k = r.child("fk");
    k.get_range("max_iterations", e.fk.max_iterations, 1, 1000);
    k.get_positive("tolerance", e.fk.tolerance);
    k.check_range("tolerance", e.fk.tolerance, 0.0, 1e-3);
    k.finish();
  }
  {
    config::Reader k = r.child("pairing");
    k.get_range("imu_delay_ms", e.imu_delay_ms, 0.0, 1000.0);
    k.get("history_samples", e.history_samples);
    k.check_range("history_samples", e.history_samples, 2, core::Estimator::kMaxHistory);
    if (e.imu_delay_ms * 1e-3 / e.ekf.sample_time_s > e.history_samples - 2)
      k.fail("history_samples", "at least imu_delay_ms / sample time + 2 (the re-filter window)",
             std::to_string(e.history_samples));
    k.get_positive("imu_pair_tolerance_us", e.imu_pair_tolerance_us);
    k.check_range("imu_pair_tolerance_us", e.imu_pair_tolerance_us, 0.0, 1e6);
    k.get_positive("imu_stale_ms", e.imu_stale_ms);
    k.check_range("imu_stale_ms", e.imu_stale_ms, 0.0, 1e4);
    k.get_range("max_gap_samples", e.max_gap_samples, 1, 1e9);
    k.finish();
  }
  {
    config::Reader k = r.child("service");
    k.get_positive("input_timeout_ms", c.input_timeout_ms);
    k.check_range("input_timeout_ms", c.input_timeout_ms, 0.0, 3.6e6);
    k.get_range("max_input_age_ms", c.max_input_age_ms, 0.0, 1e4);
    k.get_range("status_period_ms", c.status_period_ms, 1.0, 6e4);
    k.finish();
  }
  {
    config::Reader k = r.child("window");
    k.get_range("max_seq_jump", c.window.max_seq_jump, 1.0, 1e9);
    k.get_range("max_utime_jump_us", c.window.max_utime_jump_us, 1.0, 1e12);
    k.finish();
  }
  r.finish();
  return c;
}

ServiceConfig load_estimator_config(const std::string& path, const std::vector<std::string>& sets) {
  config::Reader r = config::load_service_config(path, sets);
  return read_estimator_config(r);
}

}  // namespace reflex::estimator
