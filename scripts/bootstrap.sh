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
