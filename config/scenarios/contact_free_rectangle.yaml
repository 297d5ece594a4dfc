# contact_free_rectangle: the paper's contact-free rectangle (IV-C): peak 1.41 m/s and
# 12.44 m/s^2, stopping smoothly at each corner (sin^2 acceleration pulses); no obstacle.
# Keys: every key is optional; docs/config-reference.md ("Scenario") lists them with unit,
# default, allowed values and meaning (also: reflex-bridge --config-reference). Override any
# with --set key=value.
seed: 1
contact_class: none       # the contact this scenario stages (ground truth of the analysis)
duration_s: 4.0
robot: config/robots/imes_bench_sim.yaml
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
  type: rectangle
  max_speed_mps: 1.41
  max_accel_mps2: 12.44
  max_rate_dps: 60
  max_angacc_dps2: 600
  start_dwell_s: 0.2
  center_m: [0.0, 0.0]
  size_m: [0.4, 0.4]
  corner_phi_deg: [0, 10, 0, -10]
  laps: 2
obstacle:
  enabled: false
reaction:
  max_decel_mps2: 20
