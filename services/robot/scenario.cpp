#include "scenario.h"

#include <algorithm>
#include <cmath>

#include "reflex/config/yaml_reader.h"

namespace reflex::robot {

using config::Reader;
using core::kDegToRad;

namespace {

void read_limits(Reader& r, core::MotionLimits& m) {
  double rate_dps = m.max_rate_radps / kDegToRad, acc_dps2 = m.max_angacc_radps2 / kDegToRad;
  r.get_positive("max_speed_mps", m.max_speed_mps);
  r.check_range("max_speed_mps", m.max_speed_mps, 0.0, 10.0);
  r.get_positive("max_accel_mps2", m.max_accel_mps2);
  r.check_range("max_accel_mps2", m.max_accel_mps2, 0.0, 1000.0);
  r.get_positive("max_rate_dps", rate_dps);
  r.check_range("max_rate_dps", rate_dps, 0.0, 3600.0);
  r.get_positive("max_angacc_dps2", acc_dps2);
  r.check_range("max_angacc_dps2", acc_dps2, 0.0, 1e6);
  m.max_rate_radps = rate_dps * kDegToRad;
  m.max_angacc_radps2 = acc_dps2 * kDegToRad;
}

void read_imu(Reader r, SimImuConfig& c, const SampleClock& clk) {
  r.get("position_m", c.position_m);
  r.get("euler_xyz_deg", c.euler_xyz_deg);
  r.get_range("delay_ms", c.delay_ms, 0, 50);
  r.get_range("rate_hz", c.rate_hz, 0.0, 8000.0);
  // A board at least as fast as the sample rate: every sample then holds a board sample.
  if (c.rate_hz != 0.0) r.check_range("rate_hz", c.rate_hz, clk.rate_hz(), 8000.0);
  // The delay line holds whole samples, at most 63 (core::DelayLine<.., 64>).
  const double delay_samples = c.delay_ms / clk.period_ms();
  if (std::abs(delay_samples - std::round(delay_samples)) > 1e-9 || delay_samples > 63.0)
    r.fail("delay_ms", "a whole number of samples of " + std::to_string(clk.period_ms()) + " ms, at most 63",
           std::to_string(c.delay_ms) + " ms");
  r.check_range("position_m", c.position_m.norm(), 0.0, 1.0);
  for (int i = 0; i < 3; ++i) r.check_range("euler_xyz_deg", c.euler_xyz_deg[i], -90.0, 90.0);
  core::ImuNoiseConfig& n = c.noise;
  double acc_ug = n.accel_noise_density / core::kStandardGravity * 1e6;
  double gyro_dps = n.gyro_noise_density / kDegToRad;
  double bacc_g = n.accel_bias_max / core::kStandardGravity;
  double bgyro_dps = n.gyro_bias_max / kDegToRad;
  double gres_dps = n.gyro_resolution / kDegToRad;
  r.get_range("accel_noise_ug_per_rthz", acc_ug, 0.0, 1e5);
  r.get_range("gyro_noise_dps_per_rthz", gyro_dps, 0.0, 10.0);
  r.get_range("accel_bias_max_g", bacc_g, 0.0, 1.0);
  r.get_range("gyro_bias_max_dps", bgyro_dps, 0.0, 100.0);
  r.get_range("accel_resolution_mps2", n.accel_resolution, 0.0, 1.0);
  r.get_range("gyro_resolution_dps", gres_dps, 0.0, 1.0);
  r.get_range("noise_bandwidth_hz", n.noise_bandwidth_hz, 1.0, 10000.0);
  n.accel_noise_density = acc_ug * 1e-6 * core::kStandardGravity;
  n.gyro_noise_density = gyro_dps * kDegToRad;
  n.accel_bias_max = bacc_g * core::kStandardGravity;
  n.gyro_bias_max = bgyro_dps * kDegToRad;
  n.gyro_resolution = gres_dps * kDegToRad;
  r.finish();
}

// A number or a list of numbers (a single --set value or several bursts).
void get_number_or_list(Reader& r, const std::string& key, std::vector<double>& out) {
  if (!r.has(key)) return;
  if (r.node()[key].IsSequence()) {
    r.get(key, out);
  } else {
    double v = 0.0;
    r.get(key, v, true);
    out.assign(1, v);
  }
}

void read_faults(Reader r, FaultConfig& f) {
  get_number_or_list(r, "imu_drop_start_s", f.imu_drop_start_s);
  get_number_or_list(r, "imu_drop_ms", f.imu_drop_ms);
  for (double v : f.imu_drop_start_s) r.check_range("imu_drop_start_s", v, 0.0, 3600.0);
  for (double v : f.imu_drop_ms) r.check_range("imu_drop_ms", v, 0.0, 10000.0);
  if (r.has("nan_imu_s")) get_number_or_list(r, "nan_imu_s", f.nan_imu_s);
  if (r.has("nan_joints_s")) get_number_or_list(r, "nan_joints_s", f.nan_joints_s);
  for (double v : f.nan_imu_s) r.check_range("nan_imu_s", v, 0.0, 3600.0);
  for (double v : f.nan_joints_s) r.check_range("nan_joints_s", v, 0.0, 3600.0);
  if (r.has("nan_encoders_s")) get_number_or_list(r, "nan_encoders_s", f.nan_encoders_s);
  for (double v : f.nan_encoders_s) r.check_range("nan_encoders_s", v, 0.0, 3600.0);
  const std::size_t n = f.imu_drop_start_s.size(), m = f.imu_drop_ms.size();
  if (n == 0 && m > 0)
    r.fail("imu_drop_start_s", "burst start(s) [s] with imu_drop_ms", "nothing");
  if (n > 0 && m == 0) f.imu_drop_ms.assign(n, 20.0);  // the tools' default burst length
  if (n > 0 && m == 1) f.imu_drop_ms.assign(n, f.imu_drop_ms[0]);
  if (f.imu_drop_ms.size() != n)
    r.fail("imu_drop_ms", "one length [ms] or one per burst (" + std::to_string(n) + ")",
           "a list of " + std::to_string(m));
  r.finish();
}

// The bench profile: what the paper's bench has that the ideal simulation lacks, as far as it
// is modelled (docs/bench-profile.md gives the reasoning for each value).
void apply_bench_profile(ScenarioConfig& c) {
  c.sim.imu.delay_ms = 3;                    // 3-4 ms on the bench (1.6 kHz board over EtherCAT)
  c.sim.imu.rate_hz = 1600.0;                // the BMI160's rate, integrated into the 1 kHz loop
  c.sim.drive.current_bandwidth_hz = 1000.0; // servo current loop, ~1 kHz class
  c.sim.drive.ripple_Nm = 0.2;               // ~1 % of a 20 Nm rated torque (cogging + commutation)
  c.sim.drive.ripple_cycles_per_rev = 36.0;  // a 36-slot stator, direct drive
  c.sim.drive.current_resolution_Nm = 0.02;  // CiA 402 0x6077: per mille of the rated 20 Nm
  c.sim.torque.resolution_Nm = c.sim.drive.current_resolution_Nm;
  c.sim.drive.stiffness_Nm_per_rad = 2.0e4;  // motor-link coupling: a ~230 Hz rotor mode
  c.sim.drive.damping_Nms_per_rad = 2.0;     // damping ratio ~0.07 (steel coupling)
  c.sim.drive.rotor_inertia_kgm2 = 0.01;     // of I1 = 0.064 kg m^2 (the motor's rotor)
  // Link 2's flexibility (sim.structure) is not part of the profile yet: together with the drive
  // coupling it rings up (docs/bench-profile.md).
  c.obstacle.contact_law = "hunt_crossley";  // the pylon: force from zero at first touch
}

void read_drive(Reader r, DriveConfig& d) {
  r.get_range("current_bandwidth_hz", d.current_bandwidth_hz, 0.0, 1e5);
  if (d.current_bandwidth_hz != 0.0) r.check_range("current_bandwidth_hz", d.current_bandwidth_hz, 10.0, 1e5);
  r.get_range("ripple_Nm", d.ripple_Nm, 0.0, 10.0);
  r.get_range("ripple_cycles_per_rev", d.ripple_cycles_per_rev, 0.0, 1e4);
  r.get_range("current_resolution_Nm", d.current_resolution_Nm, 0.0, 1.0);
  r.get_range("stiffness_Nm_per_rad", d.stiffness_Nm_per_rad, 0.0, 1e7);
  if (d.stiffness_Nm_per_rad != 0.0) r.check_range("stiffness_Nm_per_rad", d.stiffness_Nm_per_rad, 100.0, 1e7);
  r.get_range("damping_Nms_per_rad", d.damping_Nms_per_rad, 0.0, 1e4);
  r.get_positive("rotor_inertia_kgm2", d.rotor_inertia_kgm2);
  r.finish();
}

void read_sim(Reader r, SimConfig& s, const SampleClock& clk) {
  r.get("profile", s.profile);  // applied before (read_scenario); read here so it is a known key
  r.get_range("substeps", s.substeps, 1, 20);
  r.get_range("eq_timeconst_s", s.eq_timeconst_s, 0.0, 0.1);
  r.get_positive("eq_dampratio", s.eq_dampratio);
  r.check_range("eq_dampratio", s.eq_dampratio, 0.0, 10.0);
  r.get("eq_solimp", s.eq_solimp);
  for (int i = 0; i < 2; ++i)
    r.check_range("eq_solimp[" + std::to_string(i) + "]", s.eq_solimp[i], 0.0001, 0.99999);
  r.check_range("eq_solimp[2]", s.eq_solimp[2], 0.0, 1.0);
  r.get_range("friction_timeconst_s", s.friction_timeconst_s, 0.0, 0.1);
  // Euler with a constraint time constant below 2 steps diverges (MuJoCo's refsafe rule).
  const double dt_sub = clk.period_s() / s.substeps;
  if (s.eq_timeconst_s < 2.0 * dt_sub - 1e-12)
    r.fail("eq_timeconst_s", ">= 2 * (sample_period_s / substeps) = " + std::to_string(2.0 * dt_sub),
           std::to_string(s.eq_timeconst_s));
  if (s.friction_timeconst_s < 2.0 * dt_sub - 1e-12)
    r.fail("friction_timeconst_s", ">= 2 * (sample_period_s / substeps) = " + std::to_string(2.0 * dt_sub),
           std::to_string(s.friction_timeconst_s));
  r.get("coulomb_model", s.coulomb_model);
  r.check_one_of("coulomb_model", s.coulomb_model, {"tanh", "frictionloss"});
  {
    Reader e = r.child("encoder");
    double noise_deg = s.encoder.noise_rad / kDegToRad, res_deg = s.encoder.resolution_rad / kDegToRad;
    e.get_range("noise_deg", noise_deg, 0.0, 10.0);
    e.get_range("resolution_deg", res_deg, 0.0, 10.0);
    s.encoder.noise_rad = noise_deg * kDegToRad;
    s.encoder.resolution_rad = res_deg * kDegToRad;
    e.finish();
  }
  r.get_range("torque_noise_Nm", s.torque.noise_Nm, 0.0, 100.0);
  read_drive(r.child("drive"), s.drive);
  {
    Reader st = r.child("structure");
    st.get_range("link2_stiffness_Nm_per_rad", s.structure.link2_stiffness_Nm_per_rad, 0.0, 1e7);
    if (s.structure.link2_stiffness_Nm_per_rad != 0.0)
      st.check_range("link2_stiffness_Nm_per_rad", s.structure.link2_stiffness_Nm_per_rad, 100.0, 1e7);
    st.get_range("link2_damping_Nms_per_rad", s.structure.link2_damping_Nms_per_rad, 0.0, 1e4);
    st.finish();
  }
  s.torque.resolution_Nm = s.drive.current_resolution_Nm;  // the torque is the drive's current value
  read_imu(r.child("imu"), s.imu, clk);
  {
    Reader g = r.child("geometry");
    g.get_range("platform_radius_m", s.geometry.platform_radius_m, 0.01, 0.5);
    g.get_range("link1_radius_m", s.geometry.link1_radius_m, 0.001, 0.2);
    g.get_range("link2_radius_m", s.geometry.link2_radius_m, 0.001, 0.2);
    g.finish();
  }
  read_faults(r.child("faults"), s.faults);
  r.finish();
}

void read_trajectory(Reader r, TrajectoryConfig& t) {
  r.get("type", t.type);
  r.check_one_of("type", t.type, {"rectangle", "p2p", "fourier", "hold"});
  read_limits(r, t.limits);
  r.get_range("start_dwell_s", t.start_dwell_s, 0.0, 100.0);
  r.get("center_m", t.center_m);
  r.check_each("center_m", t.center_m, -1.0, 1.0);
  r.get("size_m", t.size_m);
  r.check_each("size_m", t.size_m, 0.0, 1.0);
  r.get("corner_phi_deg", t.corner_phi_deg);
  if (t.corner_phi_deg.size() != 4)
    r.fail("corner_phi_deg", "a list of 4 angles [deg]",
           "a list of " + std::to_string(t.corner_phi_deg.size()));
  r.check_each("corner_phi_deg", t.corner_phi_deg, -180.0, 180.0);
  r.get_range("laps", t.laps, 1, 1000);
  r.get_range("dwell_s", t.dwell_s, 0.0, 100.0);
  r.get("waypoints", t.waypoints);
  if (t.waypoints.size() < 3 || t.waypoints.size() % 3 != 0)
    r.fail("waypoints", "a flat list [x m, y m, phi deg, ...] of 3 per point, at least one point",
           "a list of " + std::to_string(t.waypoints.size()));
  for (std::size_t i = 0; i < t.waypoints.size(); ++i)
    r.check_range("waypoints[" + std::to_string(i) + "]", t.waypoints[i], i % 3 == 2 ? -180.0 : -1.0,
                  i % 3 == 2 ? 180.0 : 1.0);
  {
    Reader f = r.child("fourier");
    core::FourierConfig& c = t.fourier;
    Vec2 center(c.center[0], c.center[1]);
    double center_phi_deg = c.center[2] / kDegToRad;
    Vec3 amp_deg(c.amplitude[0], c.amplitude[1], c.amplitude[2] / kDegToRad);
    std::int64_t seed = static_cast<std::int64_t>(c.seed);
    f.get("center_m", center);
    f.get("center_phi_deg", center_phi_deg);
    f.get("amplitude_m_m_deg", amp_deg);
    f.get_range("base_frequency_hz", c.base_frequency_hz, 0.01, 10.0);
    f.get_range("harmonics", c.harmonics, 1, 20);
    f.get_range("duration_s", c.duration_s, 0.0, 3600.0);
    f.get_positive("ramp_s", c.ramp_s);
    f.check_range("ramp_s", c.ramp_s, 0.0, 100.0);
    f.get("seed", seed);
    f.check_nonnegative("seed", static_cast<double>(seed));
    // Explicit coefficients (reflex-calib excitation): flat [x m, y m, phi deg] per harmonic.
    std::vector<double> sin_flat, cos_flat;
    f.get("sin_m_m_deg", sin_flat);
    f.get("cos_m_m_deg", cos_flat);
    if (!sin_flat.empty() || !cos_flat.empty()) {
      const std::size_t H = static_cast<std::size_t>(c.harmonics);
      if (sin_flat.size() != 3 * H)
        f.fail("sin_m_m_deg", "a flat list [x m, y m, phi deg, ...] of 3 x harmonics = " +
               std::to_string(3 * H) + " numbers", "a list of " + std::to_string(sin_flat.size()));
      if (cos_flat.size() != 3 * H)
        f.fail("cos_m_m_deg", "a flat list [x m, y m, phi deg, ...] of 3 x harmonics = " +
               std::to_string(3 * H) + " numbers", "a list of " + std::to_string(cos_flat.size()));
      c.sin_coeffs.assign(H, Vec3::Zero());
      c.cos_coeffs.assign(H, Vec3::Zero());
      for (std::size_t k = 0; k < H; ++k) {
        c.sin_coeffs[k] = Vec3(sin_flat[3 * k], sin_flat[3 * k + 1], sin_flat[3 * k + 2] * kDegToRad);
        c.cos_coeffs[k] = Vec3(cos_flat[3 * k], cos_flat[3 * k + 1], cos_flat[3 * k + 2] * kDegToRad);
      }
      for (std::size_t i = 0; i < 3 * H; ++i) {
        const double lim = i % 3 == 2 ? 180.0 : 1.0;  // [m, m, deg]
        f.check_range("sin_m_m_deg[" + std::to_string(i) + "]", sin_flat[i], -lim, lim);
        f.check_range("cos_m_m_deg[" + std::to_string(i) + "]", cos_flat[i], -lim, lim);
      }
    }
    if (!(c.duration_s > 2.0 * c.ramp_s))
      f.fail("duration_s", "> 2 ramp_s = " + std::to_string(2.0 * c.ramp_s), std::to_string(c.duration_s));
    f.check_each("center_m", center, -1.0, 1.0);
    f.check_range("center_phi_deg", center_phi_deg, -180.0, 180.0);
    for (int i = 0; i < 3; ++i)
      f.check_range("amplitude_m_m_deg[" + std::to_string(i) + "]", amp_deg[i], 0.0, i < 2 ? 1.0 : 180.0);
    c.center = Vec3(center[0], center[1], center_phi_deg * kDegToRad);
    c.amplitude = Vec3(amp_deg[0], amp_deg[1], amp_deg[2] * kDegToRad);
    c.seed = static_cast<std::uint64_t>(seed);
    f.finish();
  }
  r.finish();
}

}  // namespace

ScenarioConfig load_scenario(const std::string& path, const std::vector<std::string>& sets) {
  YAML::Node root = config::load_file(path);
  for (const auto& s : sets) config::apply_override(root, s, "--set");
  ScenarioConfig c;
  c.file = path;
  {
    const auto slash = path.find_last_of('/');
    std::string stem = path.substr(slash == std::string::npos ? 0 : slash + 1);
    const auto dot = stem.rfind('.');
    c.name = dot == std::string::npos ? stem : stem.substr(0, dot);
  }
  Reader r(root, path);
  std::int64_t seed = static_cast<std::int64_t>(c.seed);
  r.get("seed", seed);
  r.check_nonnegative("seed", static_cast<double>(seed));
  c.seed = static_cast<std::uint64_t>(seed);
  r.get("sample_period_s", c.sample_period_s);
  if (const char* why = sample_period_problem(c.sample_period_s); why[0] != '\0')
    r.fail("sample_period_s", why, std::to_string(c.sample_period_s));
  const SampleClock clk(c.sample_period_s);
  r.get_range("duration_s", c.duration_s, 0.001, 3600.0);
  r.check_range("duration_s", c.duration_s, c.sample_period_s, 3600.0);
  r.get("robot", c.robot);
  r.get_range("approach_speed_mps", c.approach_speed_mps, 0.0, 3.0);
  r.get_range("watchdog_ms", c.watchdog_ms, 1.0, 10000.0);
  r.check_range("watchdog_ms", c.watchdog_ms, clk.period_ms(), 10000.0);  // at least one sample
  {
    // The profile first: it sets defaults that every other key may override.
    Reader sp = r.child("sim");
    std::string profile = c.sim.profile;
    sp.get("profile", profile);
    sp.check_one_of("profile", profile, {"ideal", "bench"});
    if (profile == "bench") apply_bench_profile(c);
    c.sim.profile = profile;
  }
  read_sim(r.child("sim"), c.sim, clk);
  read_trajectory(r.child("trajectory"), c.trajectory);
  {
    Reader o = r.child("obstacle");
    ObstacleConfig& ob = c.obstacle;
    o.get("enabled", ob.enabled);
    o.get("shape", ob.shape);
    o.check_one_of("shape", ob.shape, {"cylinder"});
    o.get("position_m", ob.position_m);
    o.check_each("position_m", ob.position_m, -2.0, 2.0);
    o.get_range("radius_m", ob.radius_m, 0.001, 0.5);
    o.get_range("stiffness_N_per_m", ob.stiffness_N_per_m, 1.0, 1e7);
    o.get_range("damping_Ns_per_m", ob.damping_Ns_per_m, 0.0, 1e5);
    o.get_range("friction_coeff", ob.friction_coeff, 0.0, 2.0);
    o.get_positive("friction_velocity_mps", ob.friction_velocity_mps);
    o.check_range("friction_velocity_mps", ob.friction_velocity_mps, 0.0, 10.0);
    o.get("contact_law", ob.contact_law);
    o.check_one_of("contact_law", ob.contact_law, {"kelvin_voigt", "hunt_crossley"});
    o.get_range("hc_exponent", ob.hc_exponent, 1.0, 3.0);
    o.get_range("hc_alpha_s_per_m", ob.hc_alpha_s_per_m, 0.0, 100.0);
    o.finish();
  }
  {
    Reader re = r.child("reaction");
    ReactionConfig& rc = c.reaction;
    double angdec_dps2 = rc.max_angdecel_radps2 / kDegToRad;
    re.get_range("max_decel_mps2", rc.max_decel_mps2, 0.1, 1000.0);
    re.get_range("max_angdecel_dps2", angdec_dps2, 1.0, 1e5);
    rc.max_angdecel_radps2 = angdec_dps2 * kDegToRad;
    Reader mv = re.child("move");
    read_limits(mv, rc.move);
    mv.finish();
    Vec3 maxd(rc.max_distance[0], rc.max_distance[1], rc.max_distance[2] / kDegToRad);
    re.get("max_distance_m_m_deg", maxd);
    for (int i = 0; i < 3; ++i)
      re.check_range("max_distance_m_m_deg[" + std::to_string(i) + "]", maxd[i], 0.0, i < 2 ? 1.0 : 180.0);
    rc.max_distance = Vec3(maxd[0], maxd[1], maxd[2] * kDegToRad);
    re.finish();
  }
  {
    Reader ct = r.child("controller");
    core::ControllerConfig& cc = c.controller;
    Vec3 f_hz, zeta;
    for (int i = 0; i < 3; ++i) {
      const double w = std::sqrt(cc.kp[i]);
      f_hz[i] = w / (2.0 * 3.14159265358979323846);
      zeta[i] = cc.kd[i] / (2.0 * w);
    }
    ct.get("bandwidth_hz", f_hz);
    ct.get("damping_ratio", zeta);
    ct.get_positive("max_torque_Nm", cc.max_torque_Nm);
    ct.check_range("max_torque_Nm", cc.max_torque_Nm, 0.0, 1000.0);
    ct.get("friction_compensation", cc.friction_compensation);
    for (int i = 0; i < 3; ++i) {
      ct.check_range("bandwidth_hz", f_hz[i], 0.1, 100.0);
      ct.check_range("damping_ratio", zeta[i], 0.05, 5.0);
      const double w = 2.0 * 3.14159265358979323846 * f_hz[i];
      cc.kp[i] = w * w;
      cc.kd[i] = 2.0 * zeta[i] * w;
    }
    ct.finish();
  }
  {
    Reader l = r.child("lockstep");
    l.get_range("first_wait_ms", c.lockstep.first_wait_ms, 0.01, 60000.0);
    l.get_range("missing_wait_ms", c.lockstep.missing_wait_ms, 0.0, 1000.0);
    l.get_range("total_timeout_s", c.lockstep.total_timeout_s, 0.01, 3600.0);
    l.get_range("spin_us", c.lockstep.spin_us, 0.0, 10000.0);
    // A first wait as long as the total timeout would end the run before any answer is counted
    // missing: the robot-side watchdog could never act.
    if (c.lockstep.first_wait_ms >= c.lockstep.total_timeout_s * 1000.0)
      l.fail("first_wait_ms",
             "less than total_timeout_s (" + std::to_string(c.lockstep.total_timeout_s) + " s)",
             std::to_string(c.lockstep.first_wait_ms) + " ms");
    l.finish();
  }
  r.finish();
  return c;
}

}  // namespace reflex::robot
