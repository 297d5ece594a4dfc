# reflex-detector configuration for recording identification excitations (excitation,
# excitation_ident): config/detector.yaml with thresholds for that trajectory. The rectangle's
# thresholds trip on the excitation before the dynamics are identified (a RETRACT at 1.77 s of
# excitation_ident, which ends the recording), so an identification run uses these; after
# identification derive the thresholds again (README, "Calibration"). Derived by
#   reflex scenario run config/scenarios/excitation_ident.yaml --seed S --out DIR_S \
#     --detector-config CONFIG_WITH_HUGE_THRESHOLDS                         (S = 1, 2, 3)
#   reflex-calib thresholds --log DIR_1/run.lcmlog,DIR_2/run.lcmlog,DIR_3/run.lcmlog --out F
# rounded up to 3 digits.
# reflex-detector configuration (core::DetectorConfig, services/core/include/reflex/core/detector.h).
primary_method: direct_ekf        # the safety service reacts to this method (the one place naming it)
mo_gains_per_s: [20, 100, 135, 200, 500]  # [1/s] momentum-observer bank, eq. (3), K_o = k I
episode_clear_s: 0.2              # [s] all components below threshold this long ends a contact episode
max_dt_s: 0.05                    # [s] larger sample gap restarts the observers
coulomb_smoothing_radps: 0.03     # [rad/s] Coulomb tanh(qd/eps) of the detector's model (0: the robot
                                  # file's 0.001); ~3x the encoder-difference rate noise, see detector.h
isolation_delay_s: 0.005          # [s] a contact event (describing detection sample k) is completed with
                                  # the isolation of the strongest direct_ekf sample in [k, k + 5 ms];
                                  # the safety reacts on sample k's exceeded flags without waiting
thresholds:  # per method [fx N, fy N, mz Nm]; contact when any |component| exceeds
  # 2 x the largest |estimate| over three contact-free excitation_ident runs (seeds 1-3) with
  # the nominal robot file, before identification: the excitation's faster rotation leaves a
  # larger model-error residual than the rectangle (direct_ekf phi 0.70 Nm against 0.678 Nm)
  direct_ekf: [7.68, 7.1, 1.41]
  direct_numeric: [22.3, 11.8, 1.6]
  mo_k20: [3.23, 3.09, 0.346]
  mo_k100: [15.6, 13.9, 1.48]
  mo_k135: [20.9, 18.5, 1.98]
  mo_k200: [30.7, 27, 2.9]
  mo_k500: [74, 64, 7.15]
isolation:
  noise_fraction: 0.25            # [-] per-axis noise used to weight the fit = fraction * direct_ekf threshold
  platform_max_radius_m: 0.005    # [m] largest line-of-action distance from the platform origin: disc
                                  # r 0.13 m * mu / sqrt(1 + mu^2); the sim's obstacle is frictionless
  line_uncertainty_m: 0.01        # [m] moment noise grows by this * |f| (EKF angular-acceleration lag at impact)
  friction_coefficient: 0.5       # [-] tangential / normal force allowed at a link contact
  link_margin_m: 0.03             # [m] implied contact point may lie this far beyond a link end
  complexity_penalty: 2.0         # [-] cost per free parameter (platform 2, link 2 2, link 1 1)
  infeasible_penalty: 16.0        # [-] cost if the implied contact point is off the body
  unknown_cost: 40.0              # [-] best cost above this: body "unknown"
classification:  # tuned on the sim's four contact scenarios (collisions 0.45 m/s, elbow clamp 0.2 m/s)
  onset_fraction: 0.35            # [-] of the threshold: the rise is timed from the last sample below it
  rise_split_s: 0.002             # [s] rise time where collision and clamping are equally likely
  rise_scale_s: 0.0007            # [s] logistic width of the rise-time feature
  speed_split_mps: 0.3            # [m/s] platform speed where the speed feature is neutral
  speed_scale_mps: 0.08           # [m/s] logistic width of the speed feature
  speed_weight: 3.0               # [-] weight of the speed feature (0: rise time only); 3 since the
                                  #     lower contact-free thresholds (Coulomb eps 0.01) cross a clamp
                                  #     within 1 ms, where rise time alone cannot tell it
