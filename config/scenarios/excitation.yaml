# excitation: a windowed Fourier excitation in x, y, phi within the task space, no contact, for
#   dynamics identification (reflex-calib): 6 harmonics of 0.2 Hz, 25 s, starting/ending at rest.
# Keys: every key is optional; docs/config-reference.md ("Scenario") lists them with unit,
# default, allowed values and meaning (also: reflex-bridge --config-reference). Override any
# with --set key=value.
seed: 1
contact_class: none       # the contact this scenario stages (ground truth of the analysis)
duration_s: 25.0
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
  type: fourier
  max_speed_mps: 1.0
  max_accel_mps2: 10.0
  max_rate_dps: 90
  max_angacc_dps2: 900
  fourier:
    center_m: [0.0, 0.0]
    center_phi_deg: 0.0
    amplitude_m_m_deg: [0.17, 0.17, 20.0]
    base_frequency_hz: 0.2
    harmonics: 6
    duration_s: 25.0
    ramp_s: 1.5
    seed: 7
obstacle:
  enabled: false
reaction:
  max_decel_mps2: 20
