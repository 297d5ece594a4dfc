# The acceptance-size campaign of issue #15: 1040 contact runs over the four contact scenarios
# (Latin hypercube, 260 per scenario) and 60 contact-free runs of 12 s (11.8 min of motion after
# each run's first 0.2 s), thresholds derived from those (factor 2, paper V-C).
#   reflex campaign run config/campaigns/acceptance.yaml --out out/acceptance [--scheduler tcp://HOST:8786]
#   reflex campaign report out/acceptance
# docs/campaigns.md explains every key.
name: acceptance
mode: lockstep
transport: auto
methods: [direct_ekf, direct_numeric, mo_k20, mo_k100, mo_k135, mo_k200, mo_k500, oracle]
contact:
  scenarios: [platform_collision, link1_collision, link2_collision, chain_clamping]
  sampling: {kind: lhs, n: 260, seed: 15}
  parameters:
    seed: {range: [1, 100000]}
    approach_speed_mps: {range: [0.1, 0.8]}               # the paper's bench: up to 0.8 m/s
    obstacle.stiffness_N_per_m: {range: [30000, 75000]}   # ISO/TS 15066 upper arm 30 .. hand 75 N/mm
    obstacle.contact_law: [kelvin_voigt, hunt_crossley]
    sim.imu.position_m:                                    # IMU 1 of docs/testbench.md, and 2 cm off
      - [-0.005, 0.001, -0.097]
      - [0.015, 0.001, -0.097]
      - [-0.005, 0.021, -0.097]
    sim.imu.euler_xyz_deg:
      - [2.8, -5.2, 2.3]
      - [0.0, 0.0, 0.0]
      - [2.8, -5.2, 12.3]
  scenario_parameters:                 # the contact point along the body each scenario touches
    platform_collision:                # rim position across the motion (0.5 head-on); below 0.4
      contact_position: {range: [0.4, 0.9]}    # chain 1's link 2 is touched first
    link1_collision:                   # fraction along chain 1's link 1 from its base joint
      contact_position: {range: [0.05, 0.95]}
    link2_collision:                   # along chain 3's link 2; beyond 0.5 the platform is first
      contact_position: {range: [0.05, 0.5]}
    chain_clamping:                    # along chain 2's link 1; beyond 0.75 its link 2 is first
      contact_position: {range: [0.05, 0.75]}
  tail_s: 0.6
contact_free:
  scenario: contact_free_rectangle
  seeds: {first: 1, count: 60}
  duration_s: 12.0
thresholds: {source: contact_free, factor: 2.0}
tradeoff_factors: [0.5, 0.625, 0.75, 0.875, 1.0, 1.5, 2.0]   # x the derived thresholds: factor 1 .. 4
timeout_s: 600
