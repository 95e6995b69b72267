#!/usr/bin/env bash
# Create .venv with the pinned dependencies (requirements.txt) and build the package with colcon.
# Idempotent: pip runs again only when requirements.txt changed; colcon build always runs (fast).
# Sourced by run_tests.sh and run_experiment.sh; leaves the venv and the install space active.
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
PYTHON="${PYTHON:-python3}"

if [ ! -x "$VENV/bin/python" ]; then
  echo "[bootstrap] creating $VENV with $($PYTHON --version)"
  "$PYTHON" -m venv "$VENV"
fi
touch "$VENV/COLCON_IGNORE"
stamp="$VENV/.requirements.sha256"
want="$(sha256sum "$ROOT/requirements.txt" | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "[bootstrap] installing requirements.txt into $VENV"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet -r "$ROOT/requirements.txt"
  echo "$want" > "$stamp"
fi

# shellcheck disable=SC1091
source "$VENV/bin/activate"

# DDS discovery never leaves this machine; logs stay inside the workspace.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_LOG_DIR="${ROS_LOG_DIR:-$ROOT/.colcon/ros_log}"
mkdir -p "$ROS_LOG_DIR"

cd "$ROOT"
echo "[bootstrap] colcon build"
colcon --log-base .colcon/log build --base-paths "$ROOT" \
  --build-base .colcon/build --install-base .colcon/install \
  --event-handlers console_cohesion- summary- >/dev/null
# shellcheck disable=SC1091
source "$ROOT/.colcon/install/setup.bash"

# numba compiles the core's kernels at their first call and caches them (core/jit.py: one
# directory per state of the core's sources): compile them now, once per change of the core,
# not in the first node that needs them.
kernel_stamp="$ROOT/.colcon/install/sr4c_contour/share/sr4c_contour/kernels.sha256"
kernel_want="$(find "$ROOT/sr4c_contour/core" -name '*.py' -print0 | sort -z \
  | xargs -0 cat | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$kernel_stamp" 2>/dev/null)" != "$kernel_want" ]; then
  echo "[bootstrap] compiling the numba kernels into their cache"
  # From outside the source tree, so that the installed package is the one imported.
  (cd "$ROOT/.colcon" && python3 -m sr4c_contour.core.warm_up)
  # The cache is one directory per state of the core's sources (core/jit.py): keep the
  # eight most recent (other checkouts share the parent), drop older ones.
  cache_root="${XDG_CACHE_HOME:-$HOME/.cache}/sr4c_contour"
  if [ -d "$cache_root" ]; then
    find "$cache_root" -mindepth 1 -maxdepth 1 -type d -name 'numba-*' -printf '%T@ %p\n' \
      | sort -rn | tail -n +9 | while read -r _ old; do rm -rf "$old"; done || true
  fi
  echo "$kernel_want" > "$kernel_stamp"
fi
