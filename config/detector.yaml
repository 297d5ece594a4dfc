# reflex-detector configuration (core::DetectorConfig, services/core/include/reflex/core/detector.h).
# Thresholds: derived from the simulation with factor 2 (paper V-C), reproducible by
#   reflex scenario run contact_free_rectangle --seed S --set duration_s=8 --set trajectory.laps=4 \
#     --detector-config CONFIG_WITH_HUGE_THRESHOLDS --out DIR          (S = 11..15, no reaction)
#   reflex-calib thresholds --log DIR11/run.lcmlog,...,DIR15/run.lcmlog --out FILE
# 5 x 7.8 s contact-free rectangle runs (1.41 m/s, 12.44 m/s^2) with the default estimator
# (config/estimator.yaml, bias states), largest |estimate| per axis x 2, rounded up to 3 digits.
# Largest contact-free |estimate| [N, N, Nm]: direct_ekf 3.79/3.24/0.357, mo_k135 10.4/9.59/1.18
# (paper Table II, real bench: direct 29/2.2, mo_k135 29/2.6; the paper's simulation 7.5 N / 0.5 Nm).
primary_method: direct_ekf        # the safety service reacts to this method (the one place naming it)
mo_gains_per_s: [20, 100, 135, 200, 500]  # [1/s] momentum-observer bank, eq. (3), K_o = k I
episode_clear_s: 0.2              # [s] all components below threshold this long ends a contact episode,
                                  # (0, 10]; ranges of every key: core/detector.h and core/isolation.h
max_dt_s: 0.05                    # [s] larger sample gap restarts the observers
coulomb_smoothing_radps: 0.03     # [rad/s] Coulomb tanh(qd/eps) of the detector's model (0: the robot
                                  # file's 0.001); ~3x the encoder-difference rate noise, see detector.h
isolation_delay_s: 0.005          # [s] a contact event (describing detection sample k) is completed with
                                  # the isolation of the strongest direct_ekf sample in [k, k + 5 ms];
                                  # the safety reacts on sample k's exceeded flags without waiting
upstream_stop_window_s: 0.3       # [s] contact is not evaluated (wrench NaN, no event) this long after a
                                  # stop the detector did not cause (robot watchdog, safety fault stop):
                                  # braking is no contact (detector_node.h)
window:                           # plausibility of the REFLEX_STATE stream
  max_seq_jump: 1000              # [samples] a seq further ahead / behind is rejected, never adopted
  max_utime_jump_us: 1000000      # [us] the same for utime
thresholds:  # per method [fx N, fy N, mz Nm]; contact when any |component| exceeds
  # (derived as the header says; on hardware derive them with `reflex-calib thresholds`)
  direct_ekf: [7.58, 6.48, 0.715]
  direct_numeric: [31.8, 25.5, 1.9]
  mo_k20: [4.04, 3.42, 0.395]
  mo_k100: [15.5, 14.5, 1.77]
  mo_k135: [20.8, 19.2, 2.37]
  mo_k200: [30.6, 28, 3.47]
  mo_k500: [73.6, 67.5, 8.19]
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
