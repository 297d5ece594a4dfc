# Contact-free runs for the suite's thresholds and false-positive figures
# (reflex scenario suite --free-campaign config/campaigns/contact_free_thresholds.yaml):
# 60 seeds x 12 s of the rectangle, 11.8 min of motion after each run's first 0.2 s.
name: contact_free_thresholds
mode: lockstep
transport: auto
contact_free:
  scenario: contact_free_rectangle
  seeds: {first: 1, count: 60}
  duration_s: 12.0
thresholds: {source: contact_free, factor: 2.0}
