# On the robot PC: the whole robot side and pipeline for the real bench (no simulator), realtime.
# The EtherCAT bridge (reflex-bridge --backend ethercat: the SOEM master on the bus of
# config/hardware/imes_bench.yaml, docs/hardware.md "The EtherCAT backend") publishes REFLEX_JOINTS /
# REFLEX_IMU and obeys REFLEX_SAFETY; estimator, detector and safety start before it. The bridge
# runs the trajectory of ${SCENARIO} (default contact_free_rectangle; reflex up --var SCENARIO=NAME)
# and needs raw-socket rights on the EtherCAT port (root or CAP_NET_RAW; docs/hardware.md, bring-up).
# Use the robot network's URL, e.g.
#   LCM_DEFAULT_URL='udpm://239.255.76.67:7667?ttl=1' reflex up config/launch/robot.yaml
# With the pipeline on another PC, start only the bridge here (the same command line as below).
description: the real bench over EtherCAT with estimator, detector and safety (no simulator)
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
  - name: bridge
    command: ${REFLEX_BIN}/reflex-bridge
    args: [--backend, ethercat, --hardware, "${REPO}/config/hardware/imes_bench.yaml",
           --robot, "${REPO}/config/robots/imes_bench.yaml",
           --scenario, "${REPO}/config/scenarios/${SCENARIO}.yaml", --mode, realtime]
    ready: none
    ends_run: true
