#include "scenario.h"

#include <algorithm>
#include <cmath>

#include "reflex/config/field_reader.h"
#include "reflex/config/robot_yaml.h"
#include "reflex/config/yaml_reader.h"
#include "reflex/service/runtime.h"

namespace reflex::robot {

using config::Reader;
using core::kDegToRad;

std::vector<double> flatten_pose_list(const std::vector<Vec3>& poses_rad) {
  std::vector<double> f;
  for (const Vec3& p : poses_rad) f.insert(f.end(), {p[0], p[1], p[2] / kDegToRad});
  return f;
}

std::vector<Vec3> unflatten_pose_list(const std::vector<double>& flat_deg) {
  if (flat_deg.size() % 3 != 0)
    throw std::invalid_argument("expected a flat list [x m, y m, phi deg, ...] of 3 per entry, got a list of " +
                                std::to_string(flat_deg.size()));
  std::vector<Vec3> p;
  for (std::size_t k = 0; k + 2 < flat_deg.size(); k += 3)
    p.emplace_back(flat_deg[k], flat_deg[k + 1], flat_deg[k + 2] * kDegToRad);
  return p;
}

double body_region_stiffness_N_per_m(const std::string& region) {
  const std::string table = service::resolve_path("config/iso_ts15066_regions.yaml", REFLEX_SOURCE_DIR);
  const YAML::Node root = config::load_file(table);
  const YAML::Node regions = root["regions"];
  if (!regions || !regions.IsMap()) throw std::invalid_argument(table + ": expected a mapping 'regions'");
  std::string known;
  for (const auto& kv : regions) {
    const std::string key = kv.first.as<std::string>();
    if (key == region) {
      const double k = kv.second["spring_N_per_mm"].as<double>();
      if (!(k > 0.0)) throw std::invalid_argument(table + ": region '" + key + "': spring_N_per_mm expected > 0");
      return 1e3 * k;
    }
    known += (known.empty() ? "" : ", ") + key;
  }
  throw std::invalid_argument("obstacle.body_region: expected one of " + known + " (" + table + "), got '" + region + "'");
}

namespace {

std::string num(double v) { return core::fields::number(v); }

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
  // Elbow play (sim.clearance) is not part of the profile: with the compliant drive train and the
  // controller it rings up (docs/bench-profile.md, "Clearance").
  c.obstacle.contact_law = "hunt_crossley";  // the pylon: force from zero at first touch
}

// Rules across keys and bounds a single key's table entry cannot state (bounds that depend on
// the sample period, "0 or at least", per-component bounds of mixed-unit lists); the table has
// checked every key's own bounds before.
void check_rules(Reader& r, const ScenarioConfig& c) {
  const SampleClock clk(c.sample_period_s);
  if (const char* why = sample_period_problem(c.sample_period_s); why[0] != '\0')
    r.fail("sample_period_s", why, num(c.sample_period_s));
  if (c.duration_s < c.sample_period_s) r.fail("duration_s", "at least one sample period", num(c.duration_s));
  if (c.watchdog_ms < clk.period_ms()) r.fail("watchdog_ms", "at least one sample period (" + num(clk.period_ms()) + " ms)", num(c.watchdog_ms));
  r.check_one_of("contact_class", c.contact_class, {"none", "collision", "clamping"});
  const SimConfig& s = c.sim;
  r.check_one_of("sim.profile", s.profile, {"ideal", "bench"});
  r.check_one_of("sim.coulomb_model", s.coulomb_model, {"tanh", "frictionloss"});
  r.check_one_of("sim.integrator", s.integrator, {"euler", "rk4"});
  // MuJoCo's frictionloss is a constraint: RK4's stages would each solve it, not a law of the state.
  if (s.integrator == "rk4" && s.coulomb_model == "frictionloss")
    r.fail("sim.integrator", "euler with sim.coulomb_model: frictionloss", s.integrator);
  for (int i = 0; i < 2; ++i)
    r.check_range("sim.eq_solimp[" + std::to_string(i) + "]", s.eq_solimp[i], 0.0001, 0.99999);
  // Euler with a constraint time constant below 2 steps diverges (MuJoCo's refsafe rule).
  const double dt_sub = clk.period_s() / s.substeps;
  if (s.eq_timeconst_s < 2.0 * dt_sub - 1e-12)
    r.fail("sim.eq_timeconst_s", ">= 2 * (sample_period_s / substeps) = " + num(2.0 * dt_sub), num(s.eq_timeconst_s));
  if (s.friction_timeconst_s < 2.0 * dt_sub - 1e-12)
    r.fail("sim.friction_timeconst_s", ">= 2 * (sample_period_s / substeps) = " + num(2.0 * dt_sub),
           num(s.friction_timeconst_s));
  const auto zero_or_at_least = [&r](const char* key, double v, double lo) {
    if (v != 0.0 && v < lo) r.fail(key, "0 or a number in [" + num(lo) + ", ...]", num(v));
  };
  zero_or_at_least("sim.drive.current_bandwidth_hz", s.drive.current_bandwidth_hz, 10.0);
  zero_or_at_least("sim.drive.stiffness_Nm_per_rad", s.drive.stiffness_Nm_per_rad, 100.0);
  zero_or_at_least("sim.structure.link2_stiffness_Nm_per_rad", s.structure.link2_stiffness_Nm_per_rad, 100.0);
  // A board at least as fast as the sample rate: every sample then holds a board sample.
  if (s.imu.rate_hz != 0.0) r.check_range("sim.imu.rate_hz", s.imu.rate_hz, clk.rate_hz(), 8000.0);
  // The delay line holds whole samples, at most 63 (core::DelayLine<.., 64>).
  const double delay_samples = s.imu.delay_ms / clk.period_ms();
  if (std::abs(delay_samples - std::round(delay_samples)) > 1e-9 || delay_samples > 63.0)
    r.fail("sim.imu.delay_ms", "a whole number of samples of " + num(clk.period_ms()) + " ms, at most 63",
           std::to_string(s.imu.delay_ms) + " ms");
  r.check_range("sim.imu.position_m", s.imu.position_m.norm(), 0.0, 1.0);
  const FaultConfig& f = s.faults;
  const std::size_t n = f.imu_drop_start_s.size(), m = f.imu_drop_ms.size();
  if (n == 0 && m > 0) r.fail("sim.faults.imu_drop_start_s", "burst start(s) [s] with imu_drop_ms", "nothing");
  if (n > 0 && m != 1 && m != n)
    r.fail("sim.faults.imu_drop_ms", "one length [ms] or one per burst (" + std::to_string(n) + ")",
           "a list of " + std::to_string(m));
  const TrajectoryConfig& t = c.trajectory;
  r.check_one_of("trajectory.type", t.type, {"rectangle", "p2p", "fourier", "hold"});
  if (t.corner_phi_deg.size() != 4)
    r.fail("trajectory.corner_phi_deg", "a list of 4 angles [deg]", "a list of " + std::to_string(t.corner_phi_deg.size()));
  if (t.waypoints.size() < 3 || t.waypoints.size() % 3 != 0)
    r.fail("trajectory.waypoints", "a flat list [x m, y m, phi deg, ...] of 3 per point, at least one point",
           "a list of " + std::to_string(t.waypoints.size()));
  for (std::size_t i = 0; i < t.waypoints.size(); i += 3)
    for (std::size_t j = i; j < i + 2; ++j) r.check_range("trajectory.waypoints[" + std::to_string(j) + "]", t.waypoints[j], -1.0, 1.0);
  const core::FourierConfig& fc = t.fourier;
  if (!(fc.duration_s > 2.0 * fc.ramp_s))
    r.fail("trajectory.fourier.duration_s", "> 2 ramp_s = " + num(2.0 * fc.ramp_s), num(fc.duration_s));
  for (int i = 0; i < 2; ++i)
    r.check_range("trajectory.fourier.amplitude_m_m_deg[" + std::to_string(i) + "]", fc.amplitude[i], 0.0, 1.0);
  if (!fc.sin_coeffs.empty() || !fc.cos_coeffs.empty()) {
    const std::size_t H = static_cast<std::size_t>(fc.harmonics);
    for (auto [key, coeffs] : {std::pair<const char*, const std::vector<Vec3>*>{"trajectory.fourier.sin_m_m_deg", &fc.sin_coeffs},
                               {"trajectory.fourier.cos_m_m_deg", &fc.cos_coeffs}}) {
      if (coeffs->size() != H)
        r.fail(key, "a flat list [x m, y m, phi deg, ...] of 3 x harmonics = " + std::to_string(3 * H) + " numbers",
               "a list of " + std::to_string(3 * coeffs->size()));
      for (std::size_t k = 0; k < H; ++k)
        for (int j = 0; j < 2; ++j)
          r.check_range(std::string(key) + "[" + std::to_string(3 * k + j) + "]", (*coeffs)[k][j], -1.0, 1.0);
    }
  }
  r.check_one_of("obstacle.shape", c.obstacle.shape, {"cylinder"});
  r.check_one_of("obstacle.contact_law", c.obstacle.contact_law, {"kelvin_voigt", "hunt_crossley"});
  for (int i = 0; i < 2; ++i)
    r.check_range("reaction.max_distance_m_m_deg[" + std::to_string(i) + "]", c.reaction.max_distance[i], 0.0, 1.0);
  // A first wait as long as the total timeout would end the run before any answer is counted
  // missing: the robot-side watchdog could never act.
  if (c.lockstep.first_wait_ms >= c.lockstep.total_timeout_s * 1000.0)
    r.fail("lockstep.first_wait_ms", "less than total_timeout_s (" + num(c.lockstep.total_timeout_s) + " s)",
           num(c.lockstep.first_wait_ms) + " ms");
}

}  // namespace

core::RobotConfig load_true_robot(const std::string& path) {
  const YAML::Node root = config::load_file(path);
  if (root.IsMap() && root["imu"])
    throw config::ConfigError(path + ": key 'imu': not used by the simulator: the simulated IMU's mounting is "
                              "the scenario's sim.imu.position_m / sim.imu.euler_xyz_deg (set it there, e.g. "
                              "--set sim.imu.position_m=[x,y,z]); remove imu: from this true-robot file");
  return config::load_robot(path);
}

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
  {
    // The profile first: it sets defaults that every other key may override.
    Reader sp = r.child("sim");
    std::string profile = c.sim.profile;
    sp.get("profile", profile);
    sp.check_one_of("profile", profile, {"ideal", "bench"});
    if (profile == "bench") apply_bench_profile(c);
  }
  try {
    config::FieldReader f(r);
    detail::visit_scenario(f, c);  // every key of the table (scenario.h)
    r.finish();
    core::fields::Validator v("scenario");
    detail::visit_scenario(v, c);
  } catch (const std::invalid_argument& e) {
    throw config::ConfigError(path + ": " + e.what());
  }
  check_rules(r, c);
  if (!c.obstacle.body_region.empty()) {
    try {
      c.obstacle.stiffness_N_per_m = body_region_stiffness_N_per_m(c.obstacle.body_region);
    } catch (const std::exception& e) {
      throw config::ConfigError(path + ": " + e.what());
    }
  }
  // Derived values.
  c.sim.torque.resolution_Nm = c.sim.drive.current_resolution_Nm;  // the torque is the drive's current value
  FaultConfig& fl = c.sim.faults;
  if (!fl.imu_drop_start_s.empty() && fl.imu_drop_ms.empty()) fl.imu_drop_ms.assign(fl.imu_drop_start_s.size(), 20.0);
  if (fl.imu_drop_ms.size() == 1) fl.imu_drop_ms.assign(fl.imu_drop_start_s.size(), fl.imu_drop_ms[0]);
  return c;
}

}  // namespace reflex::robot
