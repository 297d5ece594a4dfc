# reflex-detector configuration (core::DetectorConfig, services/core/include/reflex/core/detector.h).
# Thresholds: PROVISIONAL figures from the paper until derived from a contact-free sim log with
#   reflex-detector derive-thresholds --log LOG --out config/detector.yaml --factor 2
#   direct_ekf      7.5 N / 0.5 Nm   paper IV-C (simulation, set from the contact-free run)
#   direct_numeric  29 N / 2.2 Nm    paper Table II's direct (IMU) figures as a placeholder
#                                    (the paper gives none for the numerical baseline)
#   mo_k20..mo_k500                  paper Table II (real bench, factor 2 on a contact-free run)
primary_method: direct_ekf        # method whose events the safety service reacts to
mo_gains_per_s: [20, 100, 135, 200, 500]  # [1/s] momentum-observer bank, eq. (3), K_o = k I
episode_clear_s: 0.2              # [s] all components below threshold this long ends a contact episode
max_dt_s: 0.05                    # [s] larger sample gap restarts the observers
thresholds:  # per method [fx N, fy N, mz Nm]; contact when any |component| exceeds
  direct_ekf: [7.5, 7.5, 0.5]
  direct_numeric: [29, 29, 2.2]
  mo_k20: [13, 13, 0.8]
  mo_k100: [22, 22, 2]
  mo_k135: [29, 29, 2.6]
  mo_k200: [43, 43, 3.8]
  mo_k500: [108, 108, 9.2]
isolation:
  noise_fraction: 0.25            # [-] per-axis noise used to weight the fit = fraction * direct_ekf threshold
  platform_max_radius_m: 0.16     # [m] largest line-of-action distance from the platform origin
  friction_coefficient: 0.5       # [-] tangential / normal force allowed at a link contact
  link_margin_m: 0.03             # [m] implied contact point may lie this far beyond a link end
  complexity_penalty: 2.0         # [-] cost per free parameter (platform 3, link 2 2, link 1 1)
  infeasible_penalty: 16.0        # [-] cost if the implied contact point is off the body
  unknown_cost: 40.0              # [-] best cost above this: body "unknown"
classification:
  onset_fraction: 0.35            # [-] of the threshold: the rise is timed from the last sample below it
  rise_split_s: 0.012             # [s] rise time where collision and clamping are equally likely
  rise_scale_s: 0.004             # [s] logistic width of the rise-time feature
  speed_split_mps: 0.08           # [m/s] platform speed where the speed feature is neutral
  speed_scale_mps: 0.04           # [m/s] logistic width of the speed feature
  speed_weight: 0.5               # [-] weight of the speed feature (0: rise time only)
