#!/bin/bash
# The build options: a build without the simulator, the calibration tool and the tests configures
# (it needs neither MuJoCo, Ceres nor Catch2) and leaves those parts out; tests without the
# simulator are refused with a message naming the options. Usage: test_options.sh SOURCE_DIR VENV
set -euo pipefail
src=$1 venv=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake -S "$src" -B "$tmp/min" -G Ninja -DREFLEX_VENV="$venv" -DREFLEX_BUILD_SIM=OFF -DREFLEX_BUILD_CALIB=OFF \
      -DREFLEX_BUILD_TESTS=OFF > "$tmp/min.log" 2>&1 || { cat "$tmp/min.log"; exit 1; }
targets=$(cmake --build "$tmp/min" --target help)
# reflex_robot: the robot side a hardware backend links, without the simulator; reflex-model-check:
# shipped, so built without the tests
for t in reflex-estimator reflex-detector reflex-safety reflex-record reflex-model-check reflex_robot; do
  echo "$targets" | grep -q "^$t:" || { echo "missing target $t"; exit 1; }
done
for t in reflex-bridge reflex-inproc reflex-calib test_bridge_sim; do
  if echo "$targets" | grep -q "^$t:"; then echo "target $t built although switched off"; exit 1; fi
done
if grep -qE "^(mujoco|Ceres|Catch2)_DIR" "$tmp/min/CMakeCache.txt"; then
  echo "a switched-off dependency was looked for:"; grep -E "^(mujoco|Ceres|Catch2)_DIR" "$tmp/min/CMakeCache.txt"; exit 1
fi
set +e
out=$(cmake -S "$src" -B "$tmp/bad" -DREFLEX_VENV="$venv" -DREFLEX_BUILD_SIM=OFF 2>&1)
rc=$?
set -e
test $rc -ne 0 || { echo "REFLEX_BUILD_TESTS=ON without the simulator was accepted"; exit 1; }
echo "$out" | grep -q "REFLEX_BUILD_TESTS=OFF" || { echo "no hint in: $out"; exit 1; }
echo "minimal configuration without simulator, calibration and tests: ok; tests without the simulator refused"
