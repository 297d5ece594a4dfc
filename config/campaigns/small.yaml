# A small campaign (tests, a first look): two short contact scenarios at two approach speeds and
# two contact positions, four short contact-free runs. docs/campaigns.md explains every key.
name: small
mode: lockstep
transport: auto                  # inproc once run_scenario offers it, else udpm in a namespace per run
methods: [direct_ekf, mo_k135, oracle]
contact:
  scenarios: [platform_collision, link1_collision]
  sampling: {kind: grid}
  parameters:
    approach_speed_mps: {range: [0.3, 0.6], steps: 2}
  scenario_parameters:
    platform_collision: {contact_position: [0.5, 0.75]}   # rim position across the motion, 0.5 head-on
    link1_collision: {contact_position: [0.3, 0.6]}       # fraction along chain 1's link 1
  tail_s: 0.5
contact_free:
  scenario: contact_free_rectangle
  seeds: {first: 1, count: 2}
  duration_s: 2.0
thresholds: {source: config}
