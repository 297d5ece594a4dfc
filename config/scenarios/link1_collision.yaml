# link1_collision: link 1 of chain 1 sweeps clockwise into a pylon beside its middle while
#   the platform moves towards +x+y (contact in the cruise, other bodies >= 0.1 m away).
# Keys (all optional; defaults in services/robot/scenario.h; override any with --set key=value):
#   seed                      RNG seed of all sensor noise/biases (same seed -> identical run)
#   sample_period_s           [s] the robot side's sample period T (default 0.001; whole us; = the estimator's ekf.sample_time_s)
#   duration_s                [s] sample time; the bridge exits 0 after it
#   robot                     true-robot file (relative to the repo root allowed; --robot wins)
#   approach_speed_mps        [m/s] if > 0: speed limit of the p2p moves (contact scenarios)
#   watchdog_ms               [ms] sample time without a valid safety command -> robot stops
#   sim.profile               ideal (default) | bench: the bench's effects (docs/bench-profile.md); keys override
#   sim.substeps              MuJoCo steps per sample
#   sim.eq_timeconst_s, sim.eq_dampratio, sim.eq_solimp   loop-closure constraint softness
#   sim.friction_timeconst_s  [s] softness of MuJoCo's joint frictionloss constraint (coulomb_model frictionloss)
#   sim.coulomb_model         tanh (the robot file's smoothed law, model-consistent) | frictionloss (stick-slip)
#   sim.encoder.{noise_deg, resolution_deg}               encoders (ECN1313: 4e-4, 1.2e-5 deg)
#   sim.torque_noise_Nm       [Nm] std of the torque from motor current
#   sim.drive.{current_bandwidth_hz, ripple_Nm, ripple_cycles_per_rev, current_resolution_Nm,
#             stiffness_Nm_per_rad, damping_Nms_per_rad, rotor_inertia_kgm2}  servo drive, drive-train compliance
#   sim.structure.{link2_stiffness_Nm_per_rad, link2_damping_Nms_per_rad}  link 2 bending (0: rigid)
#   sim.imu.{position_m [m], euler_xyz_deg [deg]}         IMU mounting (E)p_S, S rel. to E
#   sim.imu.delay_ms          [ms] transport delay (bench 3-4); sim.imu.rate_hz [Hz] IMU board rate (0: ideal 1 kHz; bench 1600)
#   sim.imu.{accel_noise_ug_per_rthz, gyro_noise_dps_per_rthz, accel_bias_max_g,
#            gyro_bias_max_dps, accel_resolution_mps2, gyro_resolution_dps, noise_bandwidth_hz}
#   sim.geometry.{platform_radius_m, link1_radius_m, link2_radius_m}   contact shapes
#   sim.faults.imu_drop_start_s [s] fault drill: start(s) of IMU bursts the bridge measures but does not publish
#                             (a number or a list); sim.faults.imu_drop_ms [ms] their length(s) (one, or one each; default 20)
#   trajectory.type           rectangle | p2p | fourier | hold
#   trajectory.{max_speed_mps, max_accel_mps2, max_rate_dps, max_angacc_dps2}
#   trajectory.start_dwell_s  [s] rest before moving; trajectory.dwell_s [s] rest at each corner/waypoint
#   trajectory.{center_m, size_m, corner_phi_deg (4), laps}            rectangle
#   trajectory.waypoints      [x m, y m, phi deg, ...] p2p (first = start pose)
#   trajectory.fourier.{center_m, center_phi_deg, amplitude_m_m_deg, base_frequency_hz,
#                       harmonics, duration_s, ramp_s, seed, sin_m_m_deg, cos_m_m_deg}
#                             sin/cos_m_m_deg: explicit coefficients [x m, y m, phi deg] per harmonic
#                             (reflex-calib excitation); without them random from seed, scaled to the limits
#   obstacle.{enabled, shape (cylinder), position_m, radius_m, stiffness_N_per_m,
#             damping_Ns_per_m, friction_coeff, friction_velocity_mps,
#             contact_law (kelvin_voigt | hunt_crossley), hc_exponent, hc_alpha_s_per_m}
#             default stiffness 75 N/mm = ISO/TS 15066 body model, hand/fingers (arm 30-40 N/mm)
#   reaction.{max_decel_mps2, max_angdecel_dps2, max_distance_m_m_deg}  stop / retract limits
#   reaction.move.{max_speed_mps, max_accel_mps2, max_rate_dps, max_angacc_dps2}  retract/resume moves
#   controller.{bandwidth_hz (3), damping_ratio (3), max_torque_Nm, friction_compensation}
#   lockstep.{first_wait_ms, missing_wait_ms, total_timeout_s}  answer waits (wall clock)
seed: 1
duration_s: 1.2
robot: config/robots/imes_bench_sim.yaml
approach_speed_mps: 0.45          # p2p cruise speed at contact (paper: 0.45 m/s)
watchdog_ms: 10
sim:
  substeps: 4
  encoder: {noise_deg: 4.0e-4, resolution_deg: 1.2e-5}
  torque_noise_Nm: 0.02
  imu:
    position_m: [-0.005, 0.001, -0.097]   # IMU 1 of docs/testbench.md
    euler_xyz_deg: [2.8, -5.2, 2.3]
    # delay_ms: the profile's (ideal 0, bench 3 ms)
    accel_noise_ug_per_rthz: 180
    gyro_noise_dps_per_rthz: 0.007
    accel_bias_max_g: 0.04
    gyro_bias_max_dps: 3
    accel_resolution_mps2: 2.99e-4
    gyro_resolution_dps: 1.91e-3
trajectory:
  type: p2p
  max_speed_mps: 1.0                 # replaced by approach_speed_mps
  max_accel_mps2: 5.0
  start_dwell_s: 0.2
  waypoints: [-0.12, -0.09, 0.0, 0.1, 0.075, 0.0]   # [x m, y m, phi deg] start, target
obstacle:
  enabled: true
  shape: cylinder
  position_m: [0.6479, 0.3028]
  radius_m: 0.04
  stiffness_N_per_m: 75000           # ISO/TS 15066 hand/fingers 75 N/mm
  damping_Ns_per_m: 100
reaction:
  max_decel_mps2: 20
