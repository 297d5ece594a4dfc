#!/bin/bash
# Installs the build into a temporary prefix and builds and runs a downstream project against it
# (find_package(reflex)). Usage: test_install.sh BUILD_DIR SOURCE_DIR LCM_DIR
set -euo pipefail
build=$1 src=$2 lcm_dir=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" > "$tmp/install.log"
test -f "$tmp/prefix/lib/cmake/reflex/reflexConfig.cmake" || { echo "no reflexConfig.cmake installed"; exit 1; }
cmake -S "$src/tests/install/downstream" -B "$tmp/build" -DCMAKE_PREFIX_PATH="$tmp/prefix" \
      -Dlcm_DIR="$lcm_dir" -DCMAKE_BUILD_TYPE=Release > "$tmp/configure.log" || { cat "$tmp/configure.log"; exit 1; }
cmake --build "$tmp/build" -j1 > "$tmp/build.log" || { cat "$tmp/build.log"; exit 1; }
"$tmp/build/use_reflex"
# The installed services find the shipped configs below <prefix>/share/reflex from any directory:
# a broken installed detector.yaml must be the one the installed detector refuses (by its path).
test -x "$tmp/prefix/bin/reflex-detector" || { echo "reflex-detector not installed"; exit 1; }
echo "no_such_key: 1" >> "$tmp/prefix/share/reflex/config/detector.yaml"
set +e
out=$(cd "$tmp" && env -u REFLEX_DATA_DIR "$tmp/prefix/bin/reflex-detector" --lcm-url memq:// --max-runtime 0.1 2>&1)
rc=$?
set -e
echo "$out" | grep -q "$tmp/prefix/share/reflex/config/detector.yaml" || {
  echo "the installed detector did not read the installed config (rc $rc): $out"; exit 1; }
test $rc -ne 0 || { echo "a broken installed config was accepted"; exit 1; }
echo "installed reflex-detector read $tmp/prefix/share/reflex/config/detector.yaml (refused it as broken: rc $rc)"
# reflex-model-check is shipped: installed, it finds the installed robot file from any directory
# and passes on it; a robot file that does not exist is refused by its path.
test -x "$tmp/prefix/bin/reflex-model-check" || { echo "reflex-model-check not installed"; exit 1; }
ver=$("$tmp/prefix/bin/reflex-model-check" --version)
echo "$ver" | grep -qE '^reflex-model-check [0-9]+\.[0-9]+\.[0-9]+ \(git [0-9a-z-]+\)$' || {
  echo "reflex-model-check --version: $ver"; exit 1; }
out=$(cd "$tmp" && env -u REFLEX_DATA_DIR "$tmp/prefix/bin/reflex-model-check" 2>&1) || {
  echo "installed reflex-model-check failed: $out"; exit 1; }
echo "$out" | grep -q "($tmp/prefix/share/reflex/config/robots/imes_bench.yaml)" || {
  echo "installed reflex-model-check did not read the installed robot file: $out"; exit 1; }
echo "$out" | grep -q "result: PASS" || { echo "no PASS: $out"; exit 1; }
set +e
out=$(cd "$tmp" && "$tmp/prefix/bin/reflex-model-check" --robot no_such_robot.yaml 2>&1)
rc=$?
set -e
# a config error (the robot file) exits 2, as in every program (README "Exit codes")
test $rc -eq 2 && echo "$out" | grep -q "no_such_robot.yaml" || {
  echo "a missing robot file gave rc $rc: $out"; exit 1; }
echo "installed reflex-model-check: PASS on $tmp/prefix/share/reflex/config/robots/imes_bench.yaml, missing file refused"
