#!/usr/bin/env bash
# Set up a fresh Debian/Ubuntu machine (Python 3.11, x86_64: the lock's platform) for ptl-mj: Debian packages the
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
# Exact versions of every Python dependency, torch's CPU build included, from the committed lock
# (requirements/lock.txt: hashes checked, nothing else resolved); then the package itself, editable,
# without touching its dependencies. Reinstalled only when the lock changes (its hash is kept in the venv).
lock=requirements/lock.txt
stamp="$VENV/.ptl-mj-lock.sha256"
want=$(sha256sum "$lock" pyproject.toml | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup: installing the locked dependencies ($lock) and ptl-mj"
  log=$(mktemp)
  if ! "$py" -m pip install -q --require-hashes -r "$lock" >"$log" 2>&1; then
    grep -v "^WARNING: Location" "$log" >&2
    echo "setup: installing $lock failed (where pip does not find torch==2.13.0+cpu, set" \
         "PIP_EXTRA_INDEX_URL=https://download.pytorch.org/whl/cpu and rerun)" >&2
    exit 1
  fi
  if ! "$py" -m pip install -q --no-deps --no-build-isolation -e . >"$log" 2>&1; then
    grep -v "^WARNING: Location" "$log" >&2; echo "setup: installing ptl-mj failed" >&2; exit 1
  fi
  rm -f "$log"
  echo "$want" > "$stamp"
fi
"$py" -c "import ptl_mj.physics.arm, opensim, torch, ray.tune, optuna, gymnasium, stable_baselines3, hypothesis, mkdocs" || { echo "setup: install failed" >&2; exit 1; }
