# reflex-estimator with IMU bias states (beyond the paper): accelerometer and gyroscope biases as
# random walks. The bias is told apart from the platform acceleration only through the kinematic
# chain pose <- velocity <- acceleration, so this profile trusts it: small process noise on pose
# and velocity, the FK pose variance near its real value (encoder noise 4e-4 deg gives ~1e-5 m),
# and a jerk-sized q_acc. Measured on the synthetic rectangle with the spec bias: EKF NRMSE
# 0.0015 (x, y) against 0.012-0.014 for the paper's filter (see the estimator report).
ekf:
  kind: ekf                     # ekf (paper, Algorithm 1) | ukf (sigma-point update, same model; ukf_alpha/beta/kappa)
  bias_states: true
  q_pose: [1.0e-12, 1.0e-12, 1.0e-12]
  q_vel: [1.0e-6, 1.0e-6, 1.0e-6]
  q_acc: [1.0, 1.0, 1.0]
  r_pose: [1.0e-8, 1.0e-8, 1.0e-6]
  q_bias_acc: 1.0e-9
  q_bias_gyro: 1.0e-11
