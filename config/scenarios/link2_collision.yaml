# link2_collision: link 2 of chain 3 sweeps into a pylon beside its middle while the platform
#   moves towards +y (contact in the cruise, other bodies >= 0.1 m away).
# Keys: every key is optional; docs/config-reference.md ("Scenario") lists them with unit,
# default, allowed values and meaning (also: reflex-bridge --config-reference). Override any
# with --set key=value.
seed: 1
contact_class: collision  # the contact this scenario stages (ground truth of the analysis)
duration_s: 1.3   # kept by reflex scenario run if >= first touch + 0.1 s, else first touch + 0.6 s (docs/campaigns.md)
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
  waypoints: [0.0, -0.15, 0.0, 0.0, 0.15, 0.0]   # [x m, y m, phi deg] start, target
obstacle:
  enabled: true
  shape: cylinder
  position_m: [0.1773, -0.3181]
  radius_m: 0.04
  stiffness_N_per_m: 75000           # ISO/TS 15066 hand/fingers 75 N/mm
  damping_Ns_per_m: 100
reaction:
  max_decel_mps2: 20
