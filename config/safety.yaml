# reflex-safety configuration (core::SafetyConfig, services/core/include/reflex/core/safety.h).
# No primary_method here: the detector names its primary method (config/detector.yaml) in every
# wrench and contact event and the safety reacts to that one; the key is refused here.
collision_reaction: retract       # stop | retract (along the estimated external wrench, away from the contact)
clamping_reaction: release        # release (reverse the approach motion) | retract | stop
retract_distance_m: 0.02          # [m] translational retract displacement (Delta x = direction .* distance)
retract_rotation_rad: 0.02        # [rad] rotational retract displacement
release_distance_m: 0.03          # [m] translational release displacement
release_rotation_rad: 0.05        # [rad] rotational release displacement
release_length_m: 0.2             # [m] RELEASE reverses the approach: d = -(xd, yd, 0.2 m * phid) normalised
release_min_speed_mps: 0.01       # [m/s] slower at the detection: release along the wrench instead
reaction_duration_s: 1.0          # [s] sample time the reaction is commanded before the latched HOLD
# The safety's own deadline: budgets between the host's producer pauses (5-7 ms seen) and the
# robot-side watchdog (the bridge's watchdog_ms: 10 ms), so that its STOP comes first.
stale_sample_us: 8000             # [us] newest joints utime - newest wrench utime above this: stop
stale_wall_realtime_us: 8000      # [us] wall time a joints sample may wait for its wrench (--mode realtime)
stale_wall_lockstep_us: 500000    # [us] the same in --mode lockstep (generous: a busy machine must not trip it)
joints_silence_realtime_us: 10000 # [us] no joints sample for longer: stop (the robot-side watchdog's 10 ms; --mode realtime)
joints_silence_lockstep_us: 2000000  # [us] the same in --mode lockstep: only a dead producer (sample time is the pipeline's there), generous against a loaded machine's stalls
max_seq_gap: 2                    # [samples] missing joints / wrench samples tolerated in a row
window:                           # plausibility of the joints stream and of the answers to it
  max_seq_jump: 1000              # [samples] a seq further ahead / behind is rejected, never adopted
  max_utime_jump_us: 1000000      # [us] the same for utime
upstream_services: [bridge, estimator, detector]  # STALE / FAULT from these stops and latches
                                                  # (non-empty; each of bridge, estimator, detector once)
