# launcher test: three dummies, the second crashes after a while, the third ignores SIGINT
ready_timeout_s: 10
stop_timeout_s: 1.5
processes:
  - name: alpha
    command: "${PYTHON}"
    args: ["${TESTDIR}/dummy_service.py", --name, alpha, --dir, "${OUT}"]
  - name: crasher
    command: "${PYTHON}"
    args: ["${TESTDIR}/dummy_service.py", --name, crasher, --dir, "${OUT}", --die-after, "${DIE}", --exit-code, "7"]
  - name: stubborn
    command: "${PYTHON}"
    args: ["${TESTDIR}/dummy_service.py", --name, stubborn, --dir, "${OUT}", --ignore-sigint]
