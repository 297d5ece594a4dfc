// Scenario configuration of the robot side (config/scenarios/*.yaml): plain structs with defaults,
// read strictly on top of them (unknown keys rejected, errors name file/key/expected/actual).
// One file configures a run for every backend: the sample period, trajectory, controller, reaction,
// watchdog and lockstep keys are the robot side's (reflex_robot); `sim` and `obstacle` are the
// simulated bench's, validated for every backend so that a typo fails the same way everywhere.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "reflex/core/controller.h"
#include "reflex/core/fields.h"
#include "reflex/core/robot_config.h"
#include "reflex/core/sensor_model.h"
#include "reflex/core/trajectory.h"
#include "sample_clock.h"

namespace reflex::robot {

using core::Vec2;
using core::Vec3;
constexpr double kPi = 3.14159265358979323846;
// [x m, y m, phi deg] per entry <-> a flat list (the file's form of explicit Fourier coefficients);
// a flat list whose length is not a multiple of 3 throws std::invalid_argument.
std::vector<double> flatten_pose_list(const std::vector<core::Vec3>& poses_rad);
std::vector<core::Vec3> unflatten_pose_list(const std::vector<double>& flat_deg);

// The pylon of the paper's Fig. 9: a vertical cylinder fixed to the base, touching the robot in
// the plane. Contact is a spring-damper in N/m (MuJoCo's soft contacts give acceleration-unit
// stiffness that depends on the effective mass, so the bridge computes the force itself).
// Default stiffness 75 N/mm: ISO/TS 15066 (Annex A body model) spring constant of the hand and
// fingers; its arm regions range 30..40 N/mm (forearm/upper arm), the skull 150 N/mm.
struct ObstacleConfig {
  bool enabled = false;
  std::string shape = "cylinder";     // only "cylinder" (a circle in the motion plane)
  Vec2 position_m{0.5, 0.0};          // [m] axis in world x-y, each in [-2, 2]
  double radius_m = 0.04;             // [m] > 0
  double stiffness_N_per_m = 75000.0; // [N/m] > 0 (ISO/TS 15066 hand: 75 N/mm)
  double damping_Ns_per_m = 100.0;    // [N s/m] >= 0 (damping ratio ~0.2 for a few kg)
  double friction_coeff = 0.0;        // [-] tangential Coulomb coefficient, 0..2
  double friction_velocity_mps = 0.05;// [m/s] tanh smoothing of the friction, (0, 10]
  // Normal force law. kelvin_voigt: k pen + c pen_rate (a force step c v at the first contact
  // sample). hunt_crossley: k_n pen^n (1 + 3/2 alpha pen_rate), zero at first touch and growing
  // with the penetration, as for the bench's pylon and soft tissue; k_n is scaled so that the
  // static force at 1 mm equals stiffness_N_per_m x 1 mm (the secant stiffness there).
  std::string contact_law = "kelvin_voigt";  // kelvin_voigt | hunt_crossley
  double hc_exponent = 1.5;                  // [-] n, [1, 3] (Hertz: 1.5)
  double hc_alpha_s_per_m = 1.0;             // [s/m] alpha, [0, 100] (restitution ~0.5 at 0.5 m/s)
  // The body region the obstacle stands for (config/iso_ts15066_regions.yaml, ISO/TS 15066:2016
  // Annex A Tables A.2/A.3, our reading): sets stiffness_N_per_m to the region's effective spring
  // constant (the key's value is replaced). "" (default): the stiffness as given. The obstacle
  // stays fixed (the clamped worst case); the region's effective mass and force limits are read by
  // the run's summary (contact.iso).
  std::string body_region;
};

// [N/m] effective spring constant of an ISO/TS 15066 body region from the repository's table;
// throws std::invalid_argument naming the table and the known regions for an unknown one.
double body_region_stiffness_N_per_m(const std::string& region);

// Contact geometry of the robot bodies (radii in the plane; lengths come from the robot file).
struct BodyGeometryConfig {
  double platform_radius_m = 0.13;  // [m] the platform disc, [0.01, 0.5]
  double link1_radius_m = 0.025;    // [m] capsule radius of link 1, [0.001, 0.2]
  double link2_radius_m = 0.02;     // [m] capsule radius of link 2, [0.001, 0.2]
};

struct SimImuConfig {
  Vec3 position_m{-0.005, 0.001, -0.097};  // [m] (E)p_S: IMU 1 of docs/testbench.md, |p| <= 1
  Vec3 euler_xyz_deg{2.8, -5.2, 2.3};      // [deg] intrinsic x-y-z, S relative to E, each in [-90, 90]
  int delay_ms = 0;                        // [ms] transport delay, 0..50, a whole number of samples < 64 (bench: 3-4)
  // The IMU board's own rate: 0 = an IMU at the sample rate whose sample averages the sample
  // period centred on t_k; else the board samples at rate_hz, each averaging its own period, and
  // sample k is the mean of the board samples of (t_k - T, t_k] (bench: 1600, a BMI160 read at 1 kHz).
  double rate_hz = 0.0;                    // [Hz] 0 or [1 / sample_period_s, 8000]
  // YAML: accel_noise_ug_per_rthz [0, 1e5], gyro_noise_dps_per_rthz [0, 10], accel_bias_max_g
  // [0, 1], gyro_bias_max_dps [0, 100], accel_resolution_mps2 [0, 1], gyro_resolution_dps [0, 1],
  // noise_bandwidth_hz [1, 1e4]
  core::ImuNoiseConfig noise{};
};

// Fault drills (issue 6, section 7): bursts of IMU samples the bridge measures but does not
// publish. Burst i drops the IMU samples measured at sample times in
// [imu_drop_start_s[i], imu_drop_start_s[i] + imu_drop_ms[i]); the simulation goes on unchanged.
struct FaultConfig {
  std::vector<double> imu_drop_start_s;  // [s] burst starts, >= 0 (YAML: a number or a list)
  std::vector<double> imu_drop_ms;       // [ms] burst lengths, 0..10000 (one for all, or one each)
  // A faulty sensor: the IMU sample (angular rate and specific force), the joints sample (angles,
  // velocities and torques) or the encoders (angles and velocities; torques stay finite) measured
  // at these sample times [s] is published with NaN values. 0..3600 each.
  std::vector<double> nan_imu_s;
  std::vector<double> nan_joints_s;
  std::vector<double> nan_encoders_s;
};

// Servo drive effects the estimator does not model (all 0: an ideal drive; the bench profile's
// values and their reasoning: docs/bench-profile.md).
struct DriveConfig {
  double current_bandwidth_hz = 0.0;  // [Hz] first-order current loop per substep, 0 (instant) or [10, 1e5]
  double ripple_Nm = 0.0;             // [Nm] torque ripple amplitude on the link, [0, 10]
  double ripple_cycles_per_rev = 0.0; // [1/rev] ripple periods per revolution of the active joint, [0, 1e4]
  double current_resolution_Nm = 0.0; // [Nm] quantisation of the measured torque (current), [0, 1]
  // Drive-train compliance: a torsional spring-damper between each motor's rotor and its link 1
  // (0: rigid, the rotor's inertia stays lumped into link 1). The rotor carries
  // rotor_inertia_kgm2 of the robot file's I1; the encoder and the ripple sit on the rotor.
  double stiffness_Nm_per_rad = 0.0;   // [Nm/rad] 0 or [100, 1e7]
  double damping_Nms_per_rad = 0.0;    // [Nm s/rad] [0, 1e4]
  double rotor_inertia_kgm2 = 0.01;    // [kg m^2] (0, I1)
};

// Structural flexibility of link 2 (0: rigid): each link 2 is two halves joined by an in-plane
// bending hinge at mid-length with a torsional spring-damper (a lumped model of the link's first
// bending mode). The halves carry half the mass each, placed so that mass, centre of mass and
// inertia of the link are the robot file's at zero deflection.
struct StructureConfig {
  double link2_stiffness_Nm_per_rad = 0.0;  // [Nm/rad] 0 or [100, 1e7]
  double link2_damping_Nms_per_rad = 0.0;   // [Nm s/rad] [0, 1e4]
};

// Radial play of the passive elbow joints B_i (0: none): link 2 hangs on its hinge with two slide
// degrees of freedom in link 1's frame; within the play the offset is free, beyond it a bearing
// contact (stiffness, damping, never pulling) acts along the offset. The platform joints C_i stay
// ideal (chains 2 and 3 close there by equality constraints). docs/bench-profile.md.
struct ClearanceConfig {
  double elbow_play_mm = 0.0;              // [mm] radial play (offset radius with no force), [0, 1]
  double stiffness_N_per_m = 5.0e5;        // [N/m] bearing contact beyond the play, [1e3, 1e9] (the explicit step: <= ~7e5)
  double damping_Ns_per_m = 100.0;         // [N s/m] its damping, [0, 1e5] (damping ratio ~0.17)
};

struct SimConfig {
  // ideal: rigid, ideal drives, no IMU delay, Kelvin-Voigt contact (the defaults below); bench:
  // the paper's bench as far as modelled (kBenchProfile in scenario.cpp). Each effect's own key
  // still overrides what the profile sets.
  std::string profile = "ideal";
  // Loop closure by stiff `connect` constraints. MuJoCo's constraint rows omit the Jdot qdot
  // term and rely on the solref stabilisation, so the time constant bounds both the closure
  // error and how far the simulated acceleration departs from the rigid closed-chain one.
  int substeps = 4;                      // MuJoCo steps per sample, 1..20
  // MuJoCo's integrator: "euler" (semi-implicit Euler, the default) or "rk4" (MuJoCo 2.2's
  // classic 4-stage Runge-Kutta; the bridge's state-dependent forces are then evaluated at
  // every stage through mjcb_passive). docs/bench-profile.md, "RK4".
  std::string integrator = "euler";
  // (YAML sim.encoder noise_deg, resolution_deg [deg] in [0, 10]; sim.torque_noise_Nm in [0, 100])
  double eq_timeconst_s = 5e-4;          // [s] solref time constant of the loop closures, [2 T / substeps, 0.1]
  double eq_dampratio = 1.0;             // [-] solref damping ratio, (0, 10]
  Vec3 eq_solimp{0.9999, 0.9999, 0.001}; // solimp d0, dwidth in [1e-4, 0.99999], width [m] in [0, 1]
  double friction_timeconst_s = 5e-4;    // [s] solref of the joint frictionloss constraints, [2 dt, 0.1]

  // Coulomb friction at q_i1, q_i2: "tanh" applies the robot file's law c tanh(qd / eps) as a
  // joint force (what the core model assumes: model-consistent); "frictionloss" uses MuJoCo's
  // dry-friction constraint (true stick-slip; differs from the model near zero joint speed).
  std::string coulomb_model = "tanh";
  core::EncoderConfig encoder{};
  core::TorqueSensorConfig torque{};
  DriveConfig drive{};
  StructureConfig structure{};
  ClearanceConfig clearance{};
  SimImuConfig imu{};
  BodyGeometryConfig geometry{};
  FaultConfig faults{};
};

struct TrajectoryConfig {
  std::string type = "rectangle";  // rectangle | p2p | fourier | hold
  core::MotionLimits limits{};     // max_speed_mps, max_accel_mps2, max_rate_dps, max_angacc_dps2
  double start_dwell_s = 0.2;      // [s] rest at the start (estimators settle), [0, 100]
  // rectangle: centre [m] in [-1, 1], size [m] in [0, 1], platform angle [deg] in [-180, 180] at
  // each of the 4 corners, laps 1..1000, dwell per corner [s] in [0, 100]
  Vec2 center_m{0.0, 0.0};
  Vec2 size_m{0.4, 0.4};
  std::vector<double> corner_phi_deg{0.0, 0.0, 0.0, 0.0};
  int laps = 2;
  double dwell_s = 0.0;
  // p2p: flat list of waypoints [x m, y m, phi deg, ...] starting with the start pose (x, y in
  // [-1, 1] m, phi in [-180, 180] deg)
  std::vector<double> waypoints{0.0, 0.0, 0.0, 0.1, 0.0, 0.0};
  // fourier (YAML in m, m, deg: centre in [-1, 1] m and [-180, 180] deg, amplitude in [0, 1] m and
  // [0, 180] deg, explicit coefficients within +-1 m / +-180 deg, duration_s (2 ramp_s, 3600],
  // ramp_s (0, 100], base_frequency_hz [0.01, 10], harmonics 1..20, seed >= 0)
  core::FourierConfig fourier{};
};

struct ReactionConfig {
  double max_decel_mps2 = 20.0;        // [m/s^2] stop deceleration, [0.1, 1000]
  double max_angdecel_radps2 = 100.0;  // [rad/s^2] YAML max_angdecel_dps2 [deg/s^2] in [1, 1e5]
  core::MotionLimits move{0.2, 2.0, 0.5, 5.0};  // retract / release / resume moves
  // [m, m, rad] largest accepted retract/release component; YAML [m, m, deg] in [0, 1] m, [0, 180] deg
  Vec3 max_distance{0.2, 0.2, 0.5};
};

struct LockstepConfig {
  // [ms] wall wait for an answer while answers arrive, [0.01, 6e4]. Longer than the safety's
  // lockstep budget (stale_wall_lockstep_us, 500 ms): a stalled pipeline on a loaded machine is
  // then either waited out or stopped by the safety's own deadline, never turned into 10 missing
  // answers and a watchdog brake (seen at 200 ms with two builds running).
  double first_wait_ms = 1000.0;
  double missing_wait_ms = 1.0;   // [ms] wall wait per sample once answers are missing, [0, 1000]
  double total_timeout_s = 3.0;   // [s] no answer at all for this long ends the run (exit 1), [0.01, 3600]
  // [us] busy-poll this long before blocking for the answer, >= 0. Saves a wake-up per sample on
  // an idle multi-core machine; on a loaded 2-core one it made lockstep 2x slower (measured).
  // [0, 1e4].
  double spin_us = 0.0;
};

struct ScenarioConfig {
  std::string file;                // where it was read from
  std::string name;                // file stem
  std::uint64_t seed = 1;          // YAML: an integer >= 0
  // [s] T, the robot side's one sample period (issue 17): sample times t_k = k T, message utime
  // k T in us, the realtime period, the simulator's step. [0.0005, 0.1], whole microseconds. The
  // estimator's EKF has its own `ekf.sample_time_s` (config/estimator.yaml): the two must agree
  // (`reflex scenario run` refuses a run where they differ).
  double sample_period_s = kDefaultSamplePeriod_s;
  double duration_s = 10.0;        // [s] sample time; the bridge exits 0 after it, [0.001, 3600]
  std::string robot;               // robot file ("" -> default / --robot)
  // The contact the scenario stages (none | collision | clamping): the analysis' ground truth.
  std::string contact_class = "none";
  double approach_speed_mps = 0.0; // [m/s] if > 0 the p2p speed limit (contact scenarios), [0, 3]
  SimConfig sim{};
  TrajectoryConfig trajectory{};
  ObstacleConfig obstacle{};
  ReactionConfig reaction{};
  // YAML controller: bandwidth_hz [0.1, 100] and damping_ratio [0.05, 5] per axis (kp, kd from
  // them), max_torque_Nm (0, 1000], friction_compensation
  core::ControllerConfig controller{};
  double watchdog_ms = 10.0;       // [ms] of sample time without a valid command -> stop, [1, 1e4]
  LockstepConfig lockstep{};
};

// The scenario file's keys, once (reflex/core/fields.h): reading, bounds, the written YAML and
// the key reference (docs/config-reference.md) come from this list. File units where they differ
// from the struct's (deg, ug/rtHz, Hz for the controller gains) are converted by fields::mapped.
// Rules across keys (a delay in whole samples, a time constant above two substeps, list lengths)
// are in scenario.cpp (check_scenario_rules).
namespace detail {
using core::fields::above;
using core::fields::at_least;
using core::fields::closed;
using core::fields::Meta;
using core::fields::open_closed;

template <class V>
void visit_limits(V& v, core::MotionLimits& m) {
  v.field("max_speed_mps", m.max_speed_mps, {"m/s", open_closed(0, 10), "translational speed limit"});
  v.field("max_accel_mps2", m.max_accel_mps2, {"m/s^2", open_closed(0, 1000), "translational acceleration limit"});
  core::fields::scaled(v, "max_rate_dps", m.max_rate_radps, core::kDegToRad, {"deg/s", open_closed(0, 3600), "rotation rate limit"});
  core::fields::scaled(v, "max_angacc_dps2", m.max_angacc_radps2, core::kDegToRad,
                       {"deg/s^2", open_closed(0, 1e6), "angular acceleration limit"});
}

template <class V>
void visit_imu(V& v, SimImuConfig& c) {
  v.field("position_m", c.position_m, {"m", closed(-1, 1), "the simulated IMU's mounting (E)p_S (|p| <= 1 m); its one place: the true-robot file has no imu:"});
  v.field("euler_xyz_deg", c.euler_xyz_deg, {"deg", closed(-90, 90), "IMU mounting, intrinsic x-y-z, S relative to E"});
  v.field("delay_ms", c.delay_ms, {"ms", closed(0, 50), "transport delay, whole samples (bench 3-4)"});
  v.field("rate_hz", c.rate_hz, {"Hz", closed(0, 8000), "IMU board rate (0: ideal, one per sample; bench 1600; else >= the sample rate)"});
  core::ImuNoiseConfig& n = c.noise;
  const double g = core::kStandardGravity;
  core::fields::scaled(v, "accel_noise_ug_per_rthz", n.accel_noise_density, 1e-6 * g, {"ug/rtHz", closed(0, 1e5), "accelerometer noise density"});
  core::fields::scaled(v, "gyro_noise_dps_per_rthz", n.gyro_noise_density, core::kDegToRad, {"deg/s/rtHz", closed(0, 10), "gyroscope noise density"});
  core::fields::scaled(v, "accel_bias_max_g", n.accel_bias_max, g, {"g", closed(0, 1), "accelerometer bias ~ U(-max, max) per axis and run"});
  core::fields::scaled(v, "gyro_bias_max_dps", n.gyro_bias_max, core::kDegToRad, {"deg/s", closed(0, 100), "gyroscope bias ~ U(-max, max)"});
  v.field("accel_resolution_mps2", n.accel_resolution, {"m/s^2", closed(0, 1), "accelerometer quantisation"});
  core::fields::scaled(v, "gyro_resolution_dps", n.gyro_resolution, core::kDegToRad, {"deg/s", closed(0, 1), "gyroscope quantisation"});
  v.field("noise_bandwidth_hz", n.noise_bandwidth_hz, {"Hz", closed(1, 1e4), "bandwidth of the white noise"});
}

template <class V>
void visit_sim(V& v, SimConfig& s) {
  v.field("profile", s.profile, {"", {}, "ideal (default) | bench: the bench's effects (docs/bench-profile.md); keys override"});
  v.field("substeps", s.substeps, {"", closed(1, 20), "MuJoCo steps per sample"});
  v.field("integrator", s.integrator, {"", {}, "euler (default) | rk4 (MuJoCo's RK4, forces at every stage)"});
  v.field("eq_timeconst_s", s.eq_timeconst_s, {"s", closed(0, 0.1), "loop-closure constraint softness (>= 2 substeps)"});
  v.field("eq_dampratio", s.eq_dampratio, {"-", open_closed(0, 10), "loop-closure damping ratio"});
  v.field("eq_solimp", s.eq_solimp, {"", closed(0, 1), "loop-closure solimp d0, dwidth in [1e-4, 0.99999], width [m]"});
  v.field("friction_timeconst_s", s.friction_timeconst_s, {"s", closed(0, 0.1), "softness of the frictionloss constraint (>= 2 substeps)"});
  v.field("coulomb_model", s.coulomb_model, {"", {}, "tanh (the robot file's smoothed law, model-consistent) | frictionloss (stick-slip)"});
  v.group("encoder", "", [&](V& g) {
    core::fields::scaled(g, "noise_deg", s.encoder.noise_rad, core::kDegToRad, {"deg", closed(0, 10), "encoder noise (ECN1313: 4e-4)"});
    core::fields::scaled(g, "resolution_deg", s.encoder.resolution_rad, core::kDegToRad, {"deg", closed(0, 10), "encoder resolution (1.2e-5)"});
  });
  v.field("torque_noise_Nm", s.torque.noise_Nm, {"Nm", closed(0, 100), "std of the torque from motor current"});
  v.group("drive", "servo drive, drive-train compliance (0: ideal)", [&](V& g) {
    DriveConfig& d = s.drive;
    g.field("current_bandwidth_hz", d.current_bandwidth_hz, {"Hz", closed(0, 1e5), "current loop, 0 (instant) or >= 10"});
    g.field("ripple_Nm", d.ripple_Nm, {"Nm", closed(0, 10), "torque ripple amplitude"});
    g.field("ripple_cycles_per_rev", d.ripple_cycles_per_rev, {"1/rev", closed(0, 1e4), "ripple periods per revolution"});
    g.field("current_resolution_Nm", d.current_resolution_Nm, {"Nm", closed(0, 1), "quantisation of the measured torque (current)"});
    g.field("stiffness_Nm_per_rad", d.stiffness_Nm_per_rad, {"Nm/rad", closed(0, 1e7), "motor-link coupling, 0 (rigid) or >= 100"});
    g.field("damping_Nms_per_rad", d.damping_Nms_per_rad, {"Nm s/rad", closed(0, 1e4), "motor-link coupling damping"});
    g.field("rotor_inertia_kgm2", d.rotor_inertia_kgm2, {"kg m^2", above(0), "the rotor's share of I1"});
  });
  v.group("structure", "link 2 bending (0: rigid)", [&](V& g) {
    g.field("link2_stiffness_Nm_per_rad", s.structure.link2_stiffness_Nm_per_rad, {"Nm/rad", closed(0, 1e7), "0 or >= 100"});
    g.field("link2_damping_Nms_per_rad", s.structure.link2_damping_Nms_per_rad, {"Nm s/rad", closed(0, 1e4), ""});
  });
  v.group("clearance", "radial play of the elbow bearings (0: none)", [&](V& g) {
    g.field("elbow_play_mm", s.clearance.elbow_play_mm, {"mm", closed(0, 1), "radial play of each elbow joint B_i (0: none; ball-bearing elbows ~0.03)"});
    g.field("stiffness_N_per_m", s.clearance.stiffness_N_per_m, {"N/m", closed(1e3, 1e9), "bearing contact beyond the play"});
    g.field("damping_Ns_per_m", s.clearance.damping_Ns_per_m, {"N s/m", closed(0, 1e5), "its damping"});
  });
  v.group("imu", "", [&](V& g) { visit_imu(g, s.imu); });
  v.group("geometry", "contact shapes", [&](V& g) {
    g.field("platform_radius_m", s.geometry.platform_radius_m, {"m", closed(0.01, 0.5), "platform disc"});
    g.field("link1_radius_m", s.geometry.link1_radius_m, {"m", closed(0.001, 0.2), "link 1 capsule"});
    g.field("link2_radius_m", s.geometry.link2_radius_m, {"m", closed(0.001, 0.2), "link 2 capsule"});
  });
  v.group("faults", "fault drills", [&](V& g) {
    FaultConfig& f = s.faults;
    const Meta t{"s", closed(0, 3600), "", 0, true};
    g.field("imu_drop_start_s", f.imu_drop_start_s, {"s", closed(0, 3600), "starts of IMU bursts measured but not published", 0, true});
    g.field("imu_drop_ms", f.imu_drop_ms, {"ms", closed(0, 1e4), "their lengths (one, or one each; default 20)", 0, true});
    g.field("nan_imu_s", f.nan_imu_s, {t.unit, t.bounds, "IMU samples published as NaN", 0, true});
    g.field("nan_joints_s", f.nan_joints_s, {t.unit, t.bounds, "joints samples published as NaN", 0, true});
    g.field("nan_encoders_s", f.nan_encoders_s, {t.unit, t.bounds, "encoder values published as NaN (torques finite)", 0, true});
  });
}

template <class V>
void visit_trajectory(V& v, TrajectoryConfig& t) {
  v.field("type", t.type, {"", {}, "rectangle | p2p | fourier | hold"});
  visit_limits(v, t.limits);
  v.field("start_dwell_s", t.start_dwell_s, {"s", closed(0, 100), "rest before moving"});
  v.field("center_m", t.center_m, {"m", closed(-1, 1), "rectangle centre"});
  v.field("size_m", t.size_m, {"m", closed(0, 1), "rectangle size"});
  v.field("corner_phi_deg", t.corner_phi_deg, {"deg", closed(-180, 180), "platform angle at each of the 4 corners"});
  v.field("laps", t.laps, {"", closed(1, 1000), "rectangle laps"});
  v.field("dwell_s", t.dwell_s, {"s", closed(0, 100), "rest at each corner / waypoint"});
  v.field("waypoints", t.waypoints, {"m, m, deg", closed(-180, 180), "p2p: flat [x, y, phi, ...], first = start pose (x, y in [-1, 1])"});
  v.group("fourier", "excitation (reflex-calib)", [&](V& g) {
    core::FourierConfig& c = t.fourier;
    core::fields::mapped(
        g, "center_m", c.center, [](const Vec3& x) { return Vec2(x[0], x[1]); },
        [&c](const Vec2& f) { return Vec3(f[0], f[1], c.center[2]); }, {"m", closed(-1, 1), "centre x, y"});
    core::fields::mapped(
        g, "center_phi_deg", c.center, [](const Vec3& x) { return x[2] / core::kDegToRad; },
        [&c](double f) { return Vec3(c.center[0], c.center[1], f * core::kDegToRad); },
        {"deg", closed(-180, 180), "centre angle"});
    core::fields::scaled_each(g, "amplitude_m_m_deg", c.amplitude, Vec3(1, 1, core::kDegToRad),
                              {"m, m, deg", closed(0, 180), "max |x_j - c_j| (x, y in [0, 1])"});
    g.field("base_frequency_hz", c.base_frequency_hz, {"Hz", closed(0.01, 10), ""});
    g.field("harmonics", c.harmonics, {"", closed(1, 20), ""});
    g.field("duration_s", c.duration_s, {"s", closed(0, 3600), "> 2 ramp_s"});
    g.field("ramp_s", c.ramp_s, {"s", open_closed(0, 100), "window ramp"});
    core::fields::mapped(
        g, "seed", c.seed, [](std::uint64_t x) { return static_cast<std::int64_t>(x); },
        [](std::int64_t f) { return static_cast<std::uint64_t>(f); }, {"", at_least(0), "random coefficients' seed"});
    for (auto [key, coeffs] : {std::pair<const char*, std::vector<Vec3>*>{"sin_m_m_deg", &c.sin_coeffs},
                               {"cos_m_m_deg", &c.cos_coeffs}})
      core::fields::mapped(g, key, *coeffs, flatten_pose_list, unflatten_pose_list,
                           {"m, m, deg", closed(-180, 180), "explicit coefficients [x, y, phi] per harmonic (x, y in [-1, 1])"});
  });
}

template <class V>
void visit_scenario(V& v, ScenarioConfig& c) {
  core::fields::mapped(
      v, "seed", c.seed, [](std::uint64_t x) { return static_cast<std::int64_t>(x); },
      [](std::int64_t f) { return static_cast<std::uint64_t>(f); },
      {"", at_least(0), "RNG seed of all sensor noise and biases (same seed, identical run)"});
  v.field("contact_class", c.contact_class,
          {"", {}, "the contact the scenario stages: none | collision | clamping (ground truth of the analysis)"});
  v.field("sample_period_s", c.sample_period_s,
          {"s", closed(kMinSamplePeriod_s, kMaxSamplePeriod_s), "the robot side's sample period (whole us; = the EKF's ekf.sample_time_s)"});
  v.field("duration_s", c.duration_s, {"s", closed(0.001, 3600), "sample time; the bridge exits 0 after it"});
  v.field("robot", c.robot, {"", {}, "true-robot file (relative to the repository allowed; --robot wins)"});
  v.field("approach_speed_mps", c.approach_speed_mps, {"m/s", closed(0, 3), "if > 0: speed limit of the p2p moves (contact scenarios)"});
  v.field("watchdog_ms", c.watchdog_ms, {"ms", closed(1, 1e4), "sample time without a valid safety command: the robot stops"});
  v.group("sim", "", [&](V& g) { visit_sim(g, c.sim); });
  v.group("trajectory", "", [&](V& g) { visit_trajectory(g, c.trajectory); });
  v.group("obstacle", "the pylon (ISO/TS 15066 hand 75 N/mm, arm 30-40)", [&](V& g) {
    ObstacleConfig& o = c.obstacle;
    g.field("enabled", o.enabled, {"", {}, ""});
    g.field("shape", o.shape, {"", {}, "cylinder"});
    g.field("position_m", o.position_m, {"m", closed(-2, 2), "axis in world x-y"});
    g.field("radius_m", o.radius_m, {"m", closed(0.001, 0.5), ""});
    g.field("stiffness_N_per_m", o.stiffness_N_per_m, {"N/m", closed(1, 1e7), "contact stiffness"});
    g.field("damping_Ns_per_m", o.damping_Ns_per_m, {"N s/m", closed(0, 1e5), ""});
    g.field("friction_coeff", o.friction_coeff, {"-", closed(0, 2), "tangential Coulomb coefficient"});
    g.field("friction_velocity_mps", o.friction_velocity_mps, {"m/s", open_closed(0, 10), "tanh smoothing of the friction"});
    g.field("contact_law", o.contact_law, {"", {}, "kelvin_voigt | hunt_crossley"});
    g.field("hc_exponent", o.hc_exponent, {"-", closed(1, 3), "Hunt-Crossley n (Hertz 1.5)"});
    g.field("hc_alpha_s_per_m", o.hc_alpha_s_per_m, {"s/m", closed(0, 100), "Hunt-Crossley alpha"});
    g.field("body_region", o.body_region, {"", {}, "ISO/TS 15066 region (config/iso_ts15066_regions.yaml): sets stiffness_N_per_m"});
  });
  v.group("reaction", "stop / retract limits", [&](V& g) {
    ReactionConfig& rc = c.reaction;
    g.field("max_decel_mps2", rc.max_decel_mps2, {"m/s^2", closed(0.1, 1000), "stop deceleration"});
    core::fields::scaled(g, "max_angdecel_dps2", rc.max_angdecel_radps2, core::kDegToRad, {"deg/s^2", closed(1, 1e5), "stop angular deceleration"});
    g.group("move", "retract / release / resume moves", [&](V& m) { visit_limits(m, rc.move); });
    core::fields::scaled_each(g, "max_distance_m_m_deg", rc.max_distance, Vec3(1, 1, core::kDegToRad),
                              {"m, m, deg", closed(0, 180), "largest accepted retract / release component (x, y in [0, 1])"});
  });
  v.group("controller", "", [&](V& g) {
    core::ControllerConfig& cc = c.controller;
    // kp = (2 pi f)^2, kd = 2 zeta (2 pi f): the file gives bandwidth and damping per axis.
    core::fields::mapped(
        g, "bandwidth_hz", cc.kp, [](const Vec3& kp) { return Vec3(kp.cwiseSqrt() / (2.0 * kPi)); },
        [&cc](const Vec3& f) {
          const Vec3 zeta = cc.kd.cwiseQuotient(2.0 * cc.kp.cwiseSqrt());
          const Vec3 w = 2.0 * kPi * f;
          cc.kd = 2.0 * zeta.cwiseProduct(w);
          return Vec3(w.cwiseProduct(w));
        },
        {"Hz", closed(0.1, 100), "per axis (x, y, phi); kp = (2 pi f)^2"});
    core::fields::mapped(
        g, "damping_ratio", cc.kd, [&cc](const Vec3& kd) { return Vec3(kd.cwiseQuotient(2.0 * cc.kp.cwiseSqrt())); },
        [&cc](const Vec3& z) { return Vec3(2.0 * z.cwiseProduct(cc.kp.cwiseSqrt())); },
        {"-", closed(0.05, 5), "per axis; kd = 2 zeta sqrt(kp)"});
    g.field("max_torque_Nm", cc.max_torque_Nm, {"Nm", open_closed(0, 1000), "|tau_m,i| limit per active joint"});
    g.field("friction_compensation", cc.friction_compensation, {"", {}, "feed forward the modelled friction"});
  });
  v.group("lockstep", "", [&](V& g) {
    g.field("first_wait_ms", c.lockstep.first_wait_ms, {"ms", closed(0.01, 6e4), "wall wait for an answer while answers arrive (< total_timeout_s)"});
    g.field("missing_wait_ms", c.lockstep.missing_wait_ms, {"ms", closed(0, 1000), "wall wait per sample once answers are missing"});
    g.field("total_timeout_s", c.lockstep.total_timeout_s, {"s", closed(0.01, 3600), "no answer for this long ends the run (exit 1)"});
    g.field("spin_us", c.lockstep.spin_us, {"us", closed(0, 1e4), "busy-poll before blocking for the answer"});
  });
}
}  // namespace detail

// Reads the scenario file, applies --set overrides (dotted.key=value) and validates.
// Throws config::ConfigError naming file, key, expected and actual.
ScenarioConfig load_scenario(const std::string& path, const std::vector<std::string>& sets);

// The simulated ("true") robot file (scenario `robot:`, the bridge's --robot): config::load_robot,
// but an `imu:` key is refused. The simulated IMU's mounting has one place, the scenario's
// sim.imu.position_m / euler_xyz_deg (the MJCF's IMU site, varied per run by lever-arm and tilt
// studies); an imu: in the true-robot file was silently ignored (issue 17). The services' robot
// files (config/robots/imes_bench.yaml) keep theirs: the estimator's model of the mounting.
core::RobotConfig load_true_robot(const std::string& path);

}  // namespace reflex::robot
