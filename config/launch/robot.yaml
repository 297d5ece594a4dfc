# On the robot PC: the robot side (reflex-bridge with a hardware backend, --backend ethercat once it
# is built in; the contract any driver meets: docs/hardware.md) publishes REFLEX_JOINTS / REFLEX_IMU
# and obeys REFLEX_SAFETY; this starts the pipeline around it (realtime). Use the robot network's URL, e.g.
#   LCM_DEFAULT_URL='udpm://239.255.76.67:7667?ttl=1' reflex up config/launch/robot.yaml
description: estimator, detector and safety for a real robot (no simulator)
lcm_url: udpm://239.255.76.67:7667?ttl=1
ready_timeout_s: 20
stop_timeout_s: 3
processes:
  - name: safety
    command: ${REFLEX_BIN}/reflex-safety
    args: [--mode, realtime]
  - name: detector
    command: ${REFLEX_BIN}/reflex-detector
    args: [--config, "${REPO}/config/detector.yaml"]
  - name: estimator
    command: ${REFLEX_BIN}/reflex-estimator
