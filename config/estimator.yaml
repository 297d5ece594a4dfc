# reflex-estimator defaults: the EKF of the paper (Sec. III-B, eqs. 6-9) with IMU bias states (15
# states) and a Q/R derived from the sensor specs (docs/design.md, "Estimator tuning"). It meets
# the paper's simulation figure (NRMSE < 0.012, SNR >= 25 dB on x and y) on every seed the
# acceptance runs; the paper's own Q/R without bias states is config/estimator_paper.yaml.
# Keys not given take core::EkfConfig's built-in values (the paper's). Unknown keys are errors.
# Override single values with --set, e.g. --set pairing.imu_delay_ms=3.
ekf:
  kind: ekf                     # ekf (paper, Algorithm 1) | ukf (sigma-point update, same model; ukf_alpha/beta/kappa)
  sample_time_s: 0.001          # [s] T of eq. (6)
  p0: 0.1                       # P0 = p0 I for x, xd, xdd (the paper's)
  # The bias is told apart from the platform acceleration only through the kinematic chain
  # pose <- velocity <- acceleration, so the chain is trusted: small process noise on pose and
  # velocity, a jerk-sized one on the acceleration.
  q_pose: [1.0e-12, 1.0e-12, 1.0e-12]  # [m^2, m^2, rad^2] per sample
  q_vel: [1.0e-6, 1.0e-6, 1.0e-6]      # [(m/s)^2 ..] per sample
  q_acc: [1.0, 1.0, 1.0]               # [(m/s^2)^2 ..] per sample: ~1 m/s^2 per ms, 1000 m/s^3 jerk
  # R from the specs: FK pose (encoders 4e-4 deg give ~5e-6 m; 1e-4 m leaves room for the
  # geometry's identification error); gyroscope and accelerometer white noise over the 500 Hz
  # bandwidth of the 1 kHz samples: (0.007 deg/s/rtHz)^2 * 500 Hz and (180 ug/rtHz)^2 * 500 Hz
  r_pose: [1.0e-8, 1.0e-8, 1.0e-6]     # [m^2, m^2, rad^2]
  r_gyro: [7.5e-6, 7.5e-6, 7.5e-6]     # [(rad/s)^2] (2.7e-3 rad/s)^2
  r_acc: [1.6e-3, 1.6e-3, 1.6e-3]      # [(m/s^2)^2] (0.040 m/s^2)^2
  bias_states: true
  p0_bias_acc: 0.16             # [(m/s^2)^2] (0.04 g)^2: the spec's largest bias as one sigma
  p0_bias_gyro: 2.8e-3          # [(rad/s)^2] (3 deg/s)^2, likewise
  q_bias_acc: 1.0e-9            # [(m/s^2)^2] per sample: ~0.1 mg drift in 1 s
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
