# The simulated bench: the whole pipeline, each service its own process, started in this order.
# Each is ready when its first REFLEX_STATUS message arrives. Variables: ${REFLEX_BIN} (service
# executables, default build/bin), ${REPO}, ${SCENARIO}, ${MODE} (reflex up --var K=V).
#   reflex up                      # machine namespace (checks the multicast route)
#   reflex up --isolated           # private network namespace
description: simulated 3-RRR bench (MuJoCo bridge) with estimator, detector and safety
ready_timeout_s: 20
stop_timeout_s: 3
processes:
  - name: safety
    command: ${REFLEX_BIN}/reflex-safety
    args: [--mode, "${MODE}"]
  - name: detector
    command: ${REFLEX_BIN}/reflex-detector
    args: [--config, "${REPO}/config/detector.yaml"]
  - name: estimator
    command: ${REFLEX_BIN}/reflex-estimator
  - name: bridge
    command: ${REFLEX_BIN}/reflex-bridge
    args: [--scenario, "${REPO}/config/scenarios/${SCENARIO}.yaml", --mode, "${MODE}"]
    ready: none
    ends_run: true
