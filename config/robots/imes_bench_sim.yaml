# The "true robot" simulated by reflex-bridge (MuJoCo): physical mass properties (CAD values of
# docs/testbench.md) and the bench's identified friction. The services never read this file; they
# use imes_bench.yaml (what a user would have identified/calibrated), so identification and
# calibration have something real to find. No imu: here: the simulated IMU's true mounting (IMU 1)
# is the scenario's sim.imu.position_m / euler_xyz_deg, the one place (the MJCF's IMU site); the
# simulator refuses a true-robot file with an imu: key (robot::load_true_robot).
name: imes_bench_sim
chains:
  - {base_m: [0.6877, 0.0],     base_angle_deg: 90.0,     l1_m: 0.58152, l2_m: 0.62002, elbow: 1}
  - {base_m: [-0.3541, 0.5948], base_angle_deg: 210.7631, l1_m: 0.58121, l2_m: 0.61964, elbow: 1}
  - {base_m: [-0.3283, -0.5801], base_angle_deg: 330.4901, l1_m: 0.58215, l2_m: 0.61975, elbow: 1}
platform:
  joint_radius_m: 0.107
  joint_angles_deg: [0, 120, 240]
com: {s1_m: 0.29, s2_m: 0.311}
mass: {m1_kg: 2.272, I1_kgm2: 0.064, m2_kg: 0.75, I2_kgm2: 0.024, mP_kg: 0.642, IP_kgm2: 0.0037}
dynamics:
  # inertial: derived from `mass` (theta1..theta5 definitions in docs/testbench.md)
  friction:   # per chain [viscous active Nms/rad, viscous passive Nms/rad, Coulomb active Nm, Coulomb passive Nm]
    - [0.00165, 0.0983, 0.565, 0.0]
    - [0.00076, 0.2236, 0.645, 0.0381]
    - [0.00107, 0.0586, 0.590, 0.0]
  coulomb_smoothing_radps: 0.01
  gravity_mps2: [0.0, 0.0, -9.81]
limits:
  max_radius_m: 0.35
  max_phi_deg: 29
  q_a_min_deg: -35
  q_a_max_deg: 150
  min_det_dk: 0.2
  min_det_ik: 0.15
home: {position_m: [0.0, 0.0], phi_deg: 0.0}
