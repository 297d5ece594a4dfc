# excitation: a windowed Fourier excitation in x, y, phi within the task space, no contact, for
#   dynamics identification (reflex-calib): 6 harmonics of 0.5 Hz, 20 s, starting/ending at rest;
#   coefficients optimised for the regressor's conditioning (see trajectory: below).
# Keys: every key is optional; docs/config-reference.md ("Scenario") lists them with unit,
# default, allowed values and meaning (also: reflex-bridge --config-reference). Override any
# with --set key=value.
seed: 1
contact_class: none       # the contact this scenario stages (ground truth of the analysis)
duration_s: 20.0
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
# Optimised excitation (Swevers et al.): the Fourier coefficients below come from
#   reflex-calib excitation --robot config/robots/imes_bench.yaml --seed 7 --starts 4 --out EXC.yaml
# which starts from the random series of seeds 7..10 and minimises the condition number of the
# column-normalised regressor (theta4 held, see calib/include/reflex/calib/dyn_ident.h):
#   condition number (columns normalised, identification part) 9.775 (random, seed 7) -> 5.821
trajectory:
  type: fourier
  max_speed_mps: 1.4
  max_accel_mps2: 14
  max_rate_dps: 180
  max_angacc_dps2: 3000
  fourier:
    center_m: [0, 0]
    center_phi_deg: 0
    base_frequency_hz: 0.5
    harmonics: 6
    duration_s: 20
    ramp_s: 1
    sin_m_m_deg:   # [x m, y m, phi deg] per harmonic
      [-0.066999777, 0.111920071, 7.72224379,
       -0.0141247037, -0.0106091036, -5.50763057,
       0.0323870677, 0.0247301537, -0.385875293,
       0.00735811613, 0.00954512282, -0.877123778,
       0.00990331833, -0.0120751001, 5.83709474,
       0.011682674, -0.00163363738, -0.203184502]
    cos_m_m_deg:   # [x m, y m, phi deg] per harmonic
      [0.0909940617, -0.00999229802, -0.330482952,
       -0.0189013933, -0.000702234655, -1.22144875,
       0.0112849032, -0.0233820311, 0.513731913,
       0.00609177024, -0.00195066798, 2.45505058,
       -0.00445085122, -0.00872642233, 3.74347914,
       -0.010086127, 0.00968710868, 3.0755419]
obstacle:
  enabled: false
reaction:
  max_decel_mps2: 20
