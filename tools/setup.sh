#!/usr/bin/env bash
# One-shot set-up: installs what is missing (Debian packages, .venv) and nothing else.
# Quick (< 5 s) when everything is present. Called by `make test` / `make demo`.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"

APT_PKGS=(g++ cmake ninja-build pkg-config libeigen3-dev libceres-dev libmujoco-dev catch2
          libyaml-cpp-dev libqhull-dev libsodium-dev openjdk-17-jdk xvfb xauth iproute2 util-linux python3-venv)
PY_REQ="$here/tools/requirements.txt"

missing=()
for p in "${APT_PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "[setup] installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# Python: prefer the system python3 (Debian), whatever is first on PATH otherwise.
PY="${REFLEX_PYTHON:-python3}"
stamp=".venv/.reflex-setup-stamp"
want="$(cat "$PY_REQ" tools/pyproject.toml 2>/dev/null | sha256sum | cut -c1-16)"
if [ ! -x .venv/bin/python ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "[setup] creating/updating .venv"
  [ -x .venv/bin/python ] || "$PY" -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -r "$PY_REQ"
  .venv/bin/python -m pip install -q --no-deps -e tools
  echo "$want" > "$stamp"
fi

# Generated LCM Python package (build/lcmgen/reflex) importable from .venv.
site="$(.venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
pth="$site/reflex_lcmtypes.pth"
[ "$(cat "$pth" 2>/dev/null)" = "$here/build/lcmgen" ] || echo "$here/build/lcmgen" > "$pth"
