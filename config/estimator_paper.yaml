# reflex-estimator, the paper's EKF (Sec. III-B, IV-B, eq. 11): 9 states, bias states off, no IMU
# delay assumed; the built-in defaults of core::EkfConfig are these values. Kept for comparison:
# it misses the paper's own figure (NRMSE < 0.012, SNR >= 25 dB) on seeds whose drawn IMU bias it
# cannot absorb; the services' default is config/estimator.yaml (bias states, docs/design.md).
# Use: reflex-estimator --config config/estimator_paper.yaml. Unknown keys are errors.
ekf:
  kind: ekf                     # ekf (paper, Algorithm 1) | ukf (sigma-point update, same model; ukf_alpha/beta/kappa)
  sample_time_s: 0.001          # [s] T of eq. (6)
  p0: 0.1                       # P0 = p0 I for x, xd, xdd
  # Q_ekf, eq. (11b): per-sample variances of x_E, xd_E, xdd_E (x, y, phi)
  q_pose: [0.01, 0.01, 0.01]    # [m^2, m^2, rad^2]
  q_vel: [10.0, 10.0, 10.0]     # [(m/s)^2 ..]
  q_acc: [1.0e5, 1.0e5, 1.0e5]  # [(m/s^2)^2 ..]
  # R_ekf, eq. (11a): FK pose, gyroscope, accelerometer
  r_pose: [0.12, 0.12, 0.12]    # [m^2, m^2, rad^2]
  r_gyro: [1.6e-3, 1.6e-3, 1.6e-3]  # [(rad/s)^2]
  r_acc: [0.07, 0.07, 0.07]     # [(m/s^2)^2]
  # Beyond the paper: IMU bias random-walk states (15 states). With the paper's Q above the
  # velocity state random-walks by ~3 m/s per sample, which leaves a constant accelerometer bias
  # only weakly observable; config/estimator.yaml pairs the bias states with a Q/R that trusts
  # the kinematic chain.
  bias_states: false
  p0_bias_acc: 0.16             # [(m/s^2)^2] ~ (0.04 g)^2
  p0_bias_gyro: 2.8e-3          # [(rad/s)^2] ~ (3 deg/s)^2
  q_bias_acc: 1.0e-9            # [(m/s^2)^2] per sample
  q_bias_gyro: 1.0e-11          # [(rad/s)^2] per sample
  joseph_form: true             # Joseph covariance update (else Algorithm 1 line 7 + symmetrise)
  observability_period: 10      # [samples] Kalman rank criterion evaluated every N samples
  observability_tol: 1.0e-12    # sigma_min / sigma_max threshold of the normalised O
numeric:
  cutoff_hz: 20.0               # [Hz] baseline low-pass (paper IV-C)
fk:
  max_iterations: 20            # Newton-Raphson cap
  tolerance: 1.0e-12            # [m^2] loop-closure residual
pairing:
  imu_delay_ms: 0.0             # [ms] expected IMU transport delay (bench 3-4): freshness only
  history_samples: 16           # [samples] re-filter window for late IMU samples (<= 64)
  imu_pair_tolerance_us: 500.0  # [us] IMU pairs with the joint sample within this utime distance
  imu_stale_ms: 20.0            # [ms] newest fused IMU older than this (sample time): stale
  max_gap_samples: 200          # [samples] longer gaps re-initialise the filter
service:
  input_timeout_ms: 100.0       # [ms] wall time without joint samples: status STALE
  max_input_age_ms: 0.0         # [ms] joint sample older than this on arrival (0: off)
  status_period_ms: 100.0       # [ms]
window:                         # plausibility of the REFLEX_JOINTS / REFLEX_IMU streams
  max_seq_jump: 1000            # [samples] a seq further ahead / behind is rejected, never adopted
  max_utime_jump_us: 1000000    # [us] the same for utime
