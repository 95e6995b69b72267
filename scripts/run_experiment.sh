#!/usr/bin/env bash
# The main job: set up everything (venv, colcon build) and run the paper's experiment through
# the real node graph (trajectory, controller, robot_sim, error_logger as separate processes,
# lockstep on sim time), then analyse the bags: prints the Table 3/4 shaped tables and writes
# plots, JSON and the MCAP bags under results/graph/.
#
#   scripts/run_experiment.sh [SCENARIO] [--runs a,b] [--out DIR]   # node graph (default)
#   scripts/run_experiment.sh --offline [SCENARIO] [--runs a,b]      # same runs in one process
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/scripts/bootstrap.sh"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( $$ % 90 + 5 ))}"
if [ "${1:-}" = "--offline" ]; then
  shift
  # the install space's lib/sr4c_contour holds the executables (as for `ros2 run`); it is not
  # on PATH, so name the executable by its path
  exec "$ROOT/.colcon/install/sr4c_contour/lib/sr4c_contour/experiment" \
    --out "$ROOT/results/offline" "$@"
fi
exec "$ROOT/.colcon/install/sr4c_contour/lib/sr4c_contour/graph" "$@"
