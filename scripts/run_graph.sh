#!/usr/bin/env bash
# Run a scenario through the real node graph and analyse the bags: the `graph` command
# (sr4c_contour/supervisor/cli.py says what it does, its options and exit codes).
#
#   scripts/run_graph.sh [SCENARIO] [--runs a,b] [--out DIR]
#
# It runs the `graph` executable of the sourced workspace (AMENT_PREFIX_PATH), of the install
# prefix this script is installed in, or of the source tree's .colcon/install. This script
# sources nothing: scripts/run_experiment.sh sets up the environment and calls it.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
IFS=':' read -r -a PREFIXES <<< "${AMENT_PREFIX_PATH:-}"
for prefix in "${PREFIXES[@]}" "$HERE/../../.." "$HERE/../.colcon/install/sr4c_contour"; do
  if [ -n "$prefix" ] && [ -x "$prefix/lib/sr4c_contour/graph" ]; then
    exec "$prefix/lib/sr4c_contour/graph" "$@"
  fi
done
echo "run_graph: cannot find the sr4c_contour executable 'graph': build the package (colcon" \
     "build) and source its install/setup.bash, or use scripts/run_experiment.sh" >&2
exit 2
