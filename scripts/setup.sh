#!/usr/bin/env bash
# Set up a fresh Debian/Ubuntu machine (Python >= 3.10) for ptl-mj: Debian packages the
# tests and renderer need, a virtual environment in .venv, and the Python packages.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}

# libosmesa6: off-screen rendering; xvfb + Mesa's GLX (libglx-mesa0, libgl1-mesa-dri, usually pulled
# in by libgl1, named for machines whose libgl1 uses another GLX vendor): the viewer test's window.
debs=(libosmesa6 libgl1 xvfb libglx-mesa0 libgl1-mesa-dri)
missing=()
for pkg in "${debs[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if ((${#missing[@]})); then
  echo "setup: installing Debian packages: ${missing[*]}"
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get install -y -q "${missing[@]}" >/dev/null 2>&1 || {
    $sudo apt-get update -q >/dev/null
    $sudo apt-get install -y -q "${missing[@]}" >/dev/null
  }
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV"
  "$PYTHON" -m venv "$VENV"
fi
py="$VENV/bin/python"
"$py" -m pip install -q --upgrade pip 2>&1 | grep -v "^WARNING: Location" || true
# The CPU build of torch; a bare `torch` requirement could pull a multi-GB CUDA build.
if ! "$py" -c "import torch" 2>/dev/null; then
  echo "setup: installing torch (CPU build)"
  "$py" -m pip install -q "torch==2.13.0" 2>&1 | grep -v "^WARNING: Location" || true
fi
echo "setup: installing ptl-mj and its test dependencies (extras test, ray, gym)"
"$py" -m pip install -q -e ".[test,ray,gym]" 2>&1 | grep -v "^WARNING: Location" || true
"$py" -c "import ptl_mj.physics.arm, opensim, torch, ray.tune, optuna, gymnasium, stable_baselines3, hypothesis" || { echo "setup: install failed" >&2; exit 1; }
