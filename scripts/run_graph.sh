#!/usr/bin/env bash
# Run a scenario through the real node graph, one run after the other, and analyse the bags.
#
#   scripts/run_graph.sh [SCENARIO] [--runs a,b] [--out DIR]
#
# First write every run's parameter file (one `experiment --emit-ros-params ...` process).
# For each run: start error_logger
# (bag OUT/bags/RUN), trajectory, robot_sim and controller, each in its own process group
# (setsid), logs in OUT/logs/RUN/<node>.log and pids in OUT/logs/RUN/<node>.pid. Wait until
# robot_sim exits (it exits 0 when the run is done; the wait is bounded by a timeout derived
# from the run's duration), then stop error_logger with SIGINT (it closes the bag), then
# trajectory and controller; a process that does not exit in time gets SIGKILL to its process
# group. Finally run `analyze` on every bag into OUT and print its tables.
#
# Progress: while a run steps, a line every RUN_GRAPH_PROGRESS_S (10 s) of wall time with the
# sim time done, robot_sim's real-time factor and the time left in the run and in all runs
# (from robot_sim's diagnostics); after each run its sim time against its wall time; at the end
# the sim time of all runs against the total wall time, split into lockstep, analyze and the
# rest (process start-up, discovery, bag checks, shutdown).
#
# Start order. The logger only records what it receives after its subscriptions matched, and
# the lockstep starts as soon as the controller answers step 0. So the controller starts last:
# robot_sim re-publishes step 0 while it waits for the first command, trajectory answers each of
# those ticks, and the controller is started once the logger's diagnostics show it has
# recorded /clock, sim/true_joint_states, setpoint, path_definition and experiment_config.
# The controller itself (min_error_subscribers:=1) holds its first command back until the
# logger has matched its publishers. As a last safety net, a run whose bag lacks steps although
# every node exited 0 is repeated (up to MAX_ATTEMPTS times; lockstep runs are deterministic,
# so the numbers are the same).
#
# Executables: `ros2 run sr4c_contour <exe>` when the ros2 command exists; otherwise
# <prefix>/lib/sr4c_contour/<exe> of the sourced workspace (AMENT_PREFIX_PATH), of the install
# prefix this script is installed in (share/sr4c_contour/scripts or lib/sr4c_contour), or of
# the source tree's colcon install space (.colcon/install). This script sources nothing:
# scripts/run_experiment.sh sets up the environment and calls it.
#
# Environment: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (always), ROS_DOMAIN_ID (kept if set),
# ROS_LOG_DIR (default OUT/logs/ros); RUN_GRAPH_TIMEOUT_S overrides the per-run timeout;
# RUN_GRAPH_PROGRESS_S the period of the progress lines (s);
# PYTHON the interpreter of the helper snippets (default: that of the installed executables).
# Exit status: 0 when every node of every run exited 0 and analyze succeeded; 1 when a node
# failed or timed out (the bags are still closed and analysed); 2 for bad arguments.
set -euo pipefail
export LC_NUMERIC=C  # EPOCHREALTIME and awk with a decimal point

SCRIPT_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
STOP_TIMEOUT_S=15      # error_logger drains for up to 2 s, then writes the MCAP summary
GATE_TIMEOUT_S=30      # discovery usually takes 50 ms, sometimes 2-3 s (TOOLCHAIN.md)
STARTUP_TIMEOUT_S=60.0 # robot_sim: wall time to wait for the first command
POLL_S=0.1
PROGRESS_S="${RUN_GRAPH_PROGRESS_S:-10}"  # wall time between two progress lines of a run
MAX_ATTEMPTS=3       # a run whose bag missed steps at the start is repeated (see below)

usage() {
  sed -n '2,4p' "$0" | sed 's/^# \{0,1\}//'
}

die() {
  echo "run_graph: $*" >&2
  exit 2
}

SCENARIO=""
RUNS=""
OUT="results/graph"
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) [ $# -ge 2 ] || die "--runs needs a comma-separated list of run names"
            RUNS="$2"; shift 2 ;;
    --runs=*) RUNS="${1#--runs=}"; shift ;;
    --out) [ $# -ge 2 ] || die "--out needs a directory"
           OUT="$2"; shift 2 ;;
    --out=*) OUT="${1#--out=}"; shift ;;
    -h|--help) usage; exit 0 ;;
    -*) die "unknown option '$1' (usage: run_graph.sh [SCENARIO] [--runs a,b] [--out DIR])" ;;
    *) [ -z "$SCENARIO" ] || die "more than one scenario given: '$SCENARIO' and '$1'"
       SCENARIO="$1"; shift ;;
  esac
done
if [ -n "$SCENARIO" ] && [ ! -f "$SCENARIO" ]; then
  die "scenario file '$SCENARIO' does not exist"
fi

mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( $$ % 90 + 5 ))}"
export ROS_LOG_DIR="${ROS_LOG_DIR:-$OUT/logs/ros}"
export PYTHONUNBUFFERED=1
mkdir -p "$ROS_LOG_DIR"

# ------------------------------------------------------------------------------ executables

HAVE_ROS2=0
if command -v ros2 >/dev/null 2>&1; then
  HAVE_ROS2=1
fi

find_exe() {  # print the path of an installed sr4c_contour executable, or fail
  local name="$1" prefix candidate
  local -a prefixes=()
  if [ -n "${AMENT_PREFIX_PATH:-}" ]; then
    IFS=':' read -r -a prefixes <<< "$AMENT_PREFIX_PATH"
  fi
  for prefix in "${prefixes[@]}"; do
    candidate="$prefix/lib/sr4c_contour/$name"
    if [ -x "$candidate" ]; then echo "$candidate"; return 0; fi
  done
  for candidate in "$SCRIPT_DIR/../lib/sr4c_contour/$name" \
                   "$SCRIPT_DIR/../../../lib/sr4c_contour/$name" \
                   "$SCRIPT_DIR/../.colcon/install/sr4c_contour/lib/sr4c_contour/$name"; do
    if [ -x "$candidate" ]; then
      echo "$(cd "$(dirname "$candidate")" && pwd)/$name"
      return 0
    fi
  done
  return 1
}

declare -A EXE=()
if [ "$HAVE_ROS2" = 0 ]; then
  for name in experiment analyze reindex error_logger trajectory controller robot_sim; do
    EXE[$name]="$(find_exe "$name")" || die "cannot find the sr4c_contour executable '$name':
  no ros2 command, not in AMENT_PREFIX_PATH ('${AMENT_PREFIX_PATH:-}'), not installed next to
  this script, no $SCRIPT_DIR/../.colcon/install; build the package (colcon build) and source
  its install/setup.bash, or use scripts/run_experiment.sh"
  done
fi

exe_cmd() {  # set CMD to the command line of an executable
  if [ "$HAVE_ROS2" = 1 ]; then
    CMD=(ros2 run sr4c_contour "$1")
  else
    CMD=("${EXE[$1]}")
  fi
}

if [ -z "${PYTHON:-}" ]; then
  PYTHON=python3
  if [ "$HAVE_ROS2" = 0 ]; then
    shebang="$(head -n 1 "${EXE[experiment]}")"
    if [[ "$shebang" == '#!'*python* ]] && [ -x "${shebang#\#!}" ]; then
      PYTHON="${shebang#\#!}"
    fi
  fi
fi

# ------------------------------------------------------------------------------ the runs

# name, last step time, number of steps, control rate and timeout of every selected run; checks
# every run (keys,
# path feasibility) before the first one starts, as the offline experiment does.
if ! PLAN="$("$PYTHON" - "$SCENARIO" "$RUNS" "$STARTUP_TIMEOUT_S" <<'PY'
import sys
from sr4c_contour.analysis.experiment_cli import default_scenario_path
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import load_scenario
scenario_path, runs = sys.argv[1] or str(default_scenario_path()), sys.argv[2]
try:
    scenario = load_scenario(scenario_path)
    selected = scenario.runs if not runs else tuple(
        scenario.run(name.strip()) for name in runs.split(',') if name.strip())
    if not selected:
        raise ValueError(f'--runs {runs!r} names no run')
    setups = [build_setup(run) for run in selected]
except (ValueError, OSError) as error:
    sys.exit(f'run_graph: {error}')
print(scenario_path)
startup_s = float(sys.argv[3])
for run, setup in zip(selected, setups):
    # lockstep at a real-time factor >= 0.05, plus start-up and shutdown
    timeout_s = int(startup_s + 30 + 20 * setup.end_time_s)
    print(run.name, f'{setup.end_time_s:.9g}', setup.n_steps, run['rates.control_hz'],
          timeout_s)
PY
)"; then
  exit 2
fi
SCENARIO_PATH="$(head -n 1 <<< "$PLAN")"
mapfile -t RUN_LINES < <(tail -n +2 <<< "$PLAN")
EMIT=()
for line in "${RUN_LINES[@]}"; do
  read -r name _ <<< "$line"
  if [ -e "$OUT/bags/$name" ]; then
    die "bag directory '$OUT/bags/$name' exists already: choose another --out or remove it"
  fi
  EMIT+=(--emit-ros-params "$name" "$OUT/params/$name.yaml")
done
# Every run's parameter file, from one process (an interpreter start each would cost ~1.8 s).
mkdir -p "$OUT/params"
exe_cmd experiment
"${CMD[@]}" "$SCENARIO_PATH" "${EMIT[@]}"

# ------------------------------------------------------------------------------ processes

declare -A PID=()      # node -> pid of the current run
declare -A CODE=()     # node -> exit status of the current run
declare -a STARTED=()  # every process group this script started (pgid = pid: see start_node)
GATE_PID=""            # the helper waiting for the recorder (in this script's process group)
PROGRESS_PID=""        # the helper printing the progress of the current run

alive() {  # is the process running (not exited, not a zombie)?
  local stat
  stat="$(ps -o stat= -p "$1" 2>/dev/null)" || return 1
  [[ "$stat" != Z* ]]
}

start_node() {  # start_node NODE LOG ARGS...: own session and process group, pid in PID[NODE]
  local node="$1" log="$2"
  shift 2
  exe_cmd "$node"
  # Without job control a background job is not a process-group leader, so setsid does not
  # fork: the pid is the node's and its process group id. Bash starts background jobs with
  # SIGINT ignored, which would survive exec; env restores the default, so a node that is still
  # starting up when it is stopped ends at once instead of ignoring SIGINT.
  setsid env --default-signal=INT "${CMD[@]}" "$@" >"$log" 2>&1 </dev/null &
  local pid=$!
  PID[$node]=$pid
  STARTED+=("$pid")
  echo "$pid" > "${log%.log}.pid"
}

signal_group() {  # signal_group SIGNAL PID: the node's process group only
  kill "-$1" -- "-$2" 2>/dev/null || kill "-$1" "$2" 2>/dev/null || true
}

stop_nodes() {  # stop_nodes NODE...: SIGINT to each, bounded wait, SIGKILL; sets CODE[NODE]
  local node pid waited=0
  for node in "$@"; do
    if alive "${PID[$node]}"; then signal_group INT "${PID[$node]}"; fi
  done
  for node in "$@"; do
    pid="${PID[$node]}"
    while alive "$pid" && [ "$waited" -lt $(( STOP_TIMEOUT_S * 10 )) ]; do
      sleep "$POLL_S"
      waited=$(( waited + 1 ))
    done
    if alive "$pid"; then
      echo "run_graph: $node (pid $pid) did not exit ${STOP_TIMEOUT_S} s after SIGINT: SIGKILL" >&2
      signal_group KILL "$pid"
    fi
    CODE[$node]=0
    wait "$pid" 2>/dev/null || CODE[$node]=$?
  done
}

# shellcheck disable=SC2317  # (trap handlers)
cleanup() {  # stop whatever this script started that still runs (by process group)
  local pid waited=0 running=1
  if [ -n "$GATE_PID" ] && alive "$GATE_PID"; then kill -TERM "$GATE_PID" 2>/dev/null || true; fi
  stop_progress
  for pid in "${STARTED[@]}"; do
    if alive "$pid"; then signal_group INT "$pid"; fi
  done
  while [ "$running" = 1 ] && [ "$waited" -lt $(( STOP_TIMEOUT_S * 10 )) ]; do
    running=0
    for pid in "${STARTED[@]}"; do
      if alive "$pid"; then running=1; fi
    done
    if [ "$running" = 1 ]; then sleep "$POLL_S"; waited=$(( waited + 1 )); fi
  done
  for pid in "${STARTED[@]}"; do
    if alive "$pid"; then
      echo "run_graph: pid $pid did not exit after SIGINT: SIGKILL to its process group" >&2
      signal_group KILL "$pid"
    fi
  done
}
# shellcheck disable=SC2317
on_signal() {
  echo "run_graph: $1 received, stopping the nodes" >&2
  trap - EXIT
  cleanup
  exit "$2"
}
trap cleanup EXIT
trap 'on_signal SIGINT 130' INT
trap 'on_signal SIGTERM 143' TERM

wait_for_recorder() {  # wait until error_logger has recorded the start-up topics
  # in the background, so that a signal to this script is handled at once (wait returns)
  env --default-signal=INT "$PYTHON" - "$GATE_TIMEOUT_S" \
      "${PID[error_logger]}" "${PID[trajectory]}" "${PID[robot_sim]}" <<'PY' &
import os
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
import rclpy.signals
from sr4c_contour.ros import qos, topics

timeout_s, pids = float(sys.argv[1]), [int(p) for p in sys.argv[2:]]
wanted = ('/clock', '/' + topics.TRUE_JOINT_STATES, '/' + topics.SETPOINT,
          '/' + topics.PATH_DEFINITION, '/' + topics.EXPERIMENT_CONFIG)
counts = {}


def on_diagnostics(msg):
    for status in msg.status:
        if status.name.endswith(': recorder'):
            counts.update({kv.key: kv.value for kv in status.values})


def running(pid):
    try:
        with open(f'/proc/{pid}/stat') as stat:
            return stat.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
node = rclpy.create_node('run_graph_gate')
node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                         qos.DIAGNOSTICS_QOS)
deadline = time.monotonic() + timeout_s
ready = False
while time.monotonic() < deadline and all(running(p) for p in pids):
    rclpy.spin_once(node, timeout_sec=0.05)
    if all(int(counts.get(t, '0')) >= 1 for t in wanted):
        ready = True
        break
node.destroy_node()
rclpy.try_shutdown()
if not ready:
    missing = [t for t in wanted if int(counts.get(t, '0')) < 1]
    dead = [p for p in pids if not running(p)]
    why = f'process {dead[0]} exited' if dead else f'{timeout_s} s passed'
    sys.exit(f'run_graph: {why} before error_logger had recorded {", ".join(missing)} '
             f'(its counts: {counts or "not reported"})')
PY
  GATE_PID=$!
  wait "$GATE_PID"
}

start_progress() {  # print a progress line every PROGRESS_S from robot_sim's diagnostics
  # args: run label, end time of the run (s), sim time of the runs after it (s), runs after it,
  # wall time per run outside the lockstep so far (s), real-time factor of the previous runs
  env --default-signal=INT "$PYTHON" - "$PROGRESS_S" "$@" <<'PY' &
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
import rclpy.signals
from sr4c_contour.ros import qos, topics

period_s, label, end_s, later_sim_s, later_runs, overhead_s, rtf_before = sys.argv[1:8]
period_s, end_s, later_sim_s = float(period_s), float(end_s), float(later_sim_s)
later_runs, overhead_s, rtf_before = int(later_runs), float(overhead_s), float(rtf_before)
state = {}


def on_diagnostics(msg):
    for status in msg.status:
        if status.name.endswith(': simulation'):
            values = {kv.key: kv.value for kv in status.values}
            try:
                state['sim_s'] = float(values['sim_time_s'])
                state['rtf'] = float(values.get('real_time_factor', 'nan'))
            except (KeyError, ValueError):
                continue
            if state['sim_s'] > 0.0:  # robot_sim repeats step 0 until the first command
                state.setdefault('first', (time.monotonic(), state['sim_s']))
                state['wall'] = time.monotonic()


def minutes(seconds):
    return f'{seconds:.0f} s' if seconds < 120 else f'{seconds / 60:.1f} min'


rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
node = rclpy.create_node('run_graph_progress')
node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                         qos.DIAGNOSTICS_QOS)
next_print = time.monotonic() + period_s
try:
    while True:
        rclpy.spin_once(node, timeout_sec=0.2)
        if time.monotonic() < next_print:
            continue
        next_print += period_s
        if 'first' not in state:
            print(f'[run_graph] run {label}: waiting for the lockstep to start', flush=True)
            continue
        # robot_sim's own real-time factor (sim time over wall time of the stepping), else
        # the one seen here, else that of the previous runs
        wall0, sim0 = state['first']
        rtf = state['rtf'] if state['rtf'] > 0.0 else (
            (state['sim_s'] - sim0) / (state['wall'] - wall0) if state['wall'] > wall0
            else rtf_before)
        left_s = max(0.0, end_s - state['sim_s']) / rtf if rtf > 0 else float('inf')
        total_s = left_s + (later_sim_s / rtf + later_runs * overhead_s if rtf > 0 else 0.0)
        print(f'[run_graph] run {label}: sim time {state["sim_s"]:.1f} of {end_s:.1f} s '
              f'({100 * state["sim_s"] / end_s:.0f} %), real-time factor {rtf:.2f}, about '
              f'{minutes(left_s)} left in this run'
              + (f', {minutes(total_s)} in all' if later_runs else ''), flush=True)
finally:
    node.destroy_node()
    rclpy.try_shutdown()
PY
  PROGRESS_PID=$!
}

stop_progress() {
  if [ -n "$PROGRESS_PID" ]; then
    if alive "$PROGRESS_PID"; then kill -TERM "$PROGRESS_PID" 2>/dev/null || true; fi
    wait "$PROGRESS_PID" 2>/dev/null || true
    PROGRESS_PID=""
  fi
}

fsub() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.6f", a - b }'; }
fadd() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.6f", a + b }'; }
fdiv() {  # fdiv A B DEFAULT: A / B, or DEFAULT when B is not positive
  awk -v a="$1" -v b="$2" -v d="$3" 'BEGIN { if (b > 0) printf "%.6f", a / b; else print d }'
}
fmt1() { printf '%.1f' "$1"; }
fmt2() { printf '%.2f' "$1"; }

recording_complete() {  # recording_complete BAG N_STEPS CONTROL_HZ: every step on every topic?
  "$PYTHON" - "$@" <<'PY'
import sys

from sr4c_contour.analysis.bag_reader import read_bag
from sr4c_contour.analysis.bag_records import message_stamps_ns, STEP_TOPICS
from sr4c_contour.core.sim.step_time import step_index

bag, n_steps, control_hz = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
names = {'/' + topic: topic for topic in STEP_TOPICS}
data = read_bag(bag, names)
missing = {}
for name, topic in names.items():
    steps = {step_index(t, control_hz) for _, msg in data.get(name, [])
             for t in message_stamps_ns(topic, msg)}
    absent = sorted(set(range(n_steps)) - steps)
    if absent:
        missing[name] = absent
for name, absent in missing.items():
    print(f'run_graph: the bag lacks {len(absent)} of {n_steps} steps of {name} (steps '
          f'{absent[0]}..{absent[-1]})', file=sys.stderr)
sys.exit(1 if missing else 0)
PY
}

run_once() {  # one attempt of run RUN; sets RUN_FAILED
  START_S=$EPOCHREALTIME
  PID=()
  local common=(--ros-args --params-file "$PARAMS")
  start_node error_logger "$LOGS/error_logger.log" "${common[@]}" -p use_sim_time:=true \
    -p "bag_path:=$BAG" -p diagnostics_period_s:=0.1
  start_node trajectory "$LOGS/trajectory.log" "${common[@]}" -p use_sim_time:=true \
    -p "run_name:=$RUN"
  start_node robot_sim "$LOGS/robot_sim.log" "${common[@]}" -p use_sim_time:=false \
    -p "startup_timeout_s:=$STARTUP_TIMEOUT_S"
  RUN_FAILED=0
  CONTROLLER_S=$EPOCHREALTIME
  if wait_for_recorder; then
    CONTROLLER_S=$EPOCHREALTIME
    start_node controller "$LOGS/controller.log" "${common[@]}" -p use_sim_time:=true \
      -p min_error_subscribers:=1
    start_progress "$RUN ($RUN_INDEX of ${#RUN_LINES[@]})" "$END_TIME_S" "$LATER_SIM_S" \
      "$(( ${#RUN_LINES[@]} - RUN_INDEX ))" "$(fdiv "$TOTAL_OVERHEAD_S" $(( RUN_INDEX - 1 )) 15)" \
      "$(fdiv "$TOTAL_SIM_S" "$TOTAL_STEPPING_S" 0.3)"
  else
    RUN_FAILED=1
  fi

  # robot_sim ends the run; the controller may die on the way (robot_sim then times out into
  # its safe state and finishes the run); the logger and trajectory must keep running.
  local deadline=$(( SECONDS + TIMEOUT_S )) node
  while [ "$RUN_FAILED" = 0 ] && alive "${PID[robot_sim]}"; do
    for node in error_logger trajectory; do
      if ! alive "${PID[$node]}"; then
        echo "run_graph: $node exited during run $RUN (see $LOGS/$node.log)" >&2
        RUN_FAILED=1
      fi
    done
    if [ "$SECONDS" -ge "$deadline" ]; then
      echo "run_graph: run $RUN did not finish within $TIMEOUT_S s: stopping it" >&2
      RUN_FAILED=1
    fi
    [ "$RUN_FAILED" = 1 ] || sleep "$POLL_S"
  done

  RUN_END_S=$EPOCHREALTIME
  stop_progress
  # robot_sim first (still running only after a failure); then the logger closes the bag while
  # trajectory and controller shut down
  CODE=()
  stop_nodes robot_sim
  if [ -n "${PID[controller]:-}" ]; then
    stop_nodes error_logger trajectory controller
  else
    stop_nodes error_logger trajectory
  fi
  if [ ! -f "$BAG/metadata.yaml" ] && compgen -G "$BAG/*.mcap" >/dev/null; then
    # the logger died or was killed before closing the bag: rebuild it from its flushed chunks
    # (the run still counts as failed), so that analyze can say what it holds
    exe_cmd reindex
    "${CMD[@]}" "$BAG" || true
  fi
  for node in robot_sim error_logger trajectory controller; do
    [ -n "${CODE[$node]:-}" ] || continue
    if [ "${CODE[$node]}" != 0 ]; then
      echo "run_graph: $node of run $RUN exited with status ${CODE[$node]}" \
           "(see $LOGS/$node.log)" >&2
      RUN_FAILED=1
    fi
  done
  local summary
  summary="$(grep -E 'run (complete|NOT complete|FAILED)|interrupted:' "$LOGS/robot_sim.log" | tail -n 1 \
             | sed 's/^.*\]: //' || true)"
  echo "[run_graph] run $RUN: ${summary:-no summary from robot_sim}"
  local now=$EPOCHREALTIME stepping_s
  # robot_sim's wall time of the lockstep (first command to last step); without it, the time
  # from the controller's start to robot_sim's exit
  stepping_s="$(sed -n 's/.*, wall time \([0-9.]*\) s, real-time factor.*/\1/p' <<< "$summary")"
  [ -n "$stepping_s" ] || stepping_s="$(fsub "$RUN_END_S" "$CONTROLLER_S")"
  RUN_WALL_S="$(fsub "$now" "$START_S")"
  RUN_STEPPING_S="$stepping_s"
  echo "[run_graph] run $RUN: $END_TIME_S s of sim time in $(fmt1 "$stepping_s") s of" \
       "lockstep (real-time factor $(fmt2 "$(fdiv "$END_TIME_S" "$stepping_s" 0)"));" \
       "$(fmt1 "$RUN_WALL_S") s in all with start-up (until the controller starts" \
       "$(fmt1 "$(fsub "$CONTROLLER_S" "$START_S")") s) and shutdown" \
       "($(fmt1 "$(fsub "$now" "$RUN_END_S")") s)"
}

FAILED=0
BAGS=()
EXPERIMENT_START_S=$EPOCHREALTIME
LATER_SIM_S=0          # sim time of the runs after the current one
for line in "${RUN_LINES[@]}"; do
  read -r _ end_s _ <<< "$line"
  LATER_SIM_S="$(fadd "$LATER_SIM_S" "$end_s")"
done
TOTAL_SIM_S=0          # sim time stepped so far (every attempt)
TOTAL_STEPPING_S=0     # wall time of that, from the controller's start to robot_sim's exit
TOTAL_OVERHEAD_S=0     # wall time of the runs outside the stepping (start-up, shutdown, checks)
RUN_INDEX=0
for line in "${RUN_LINES[@]}"; do
  read -r RUN END_TIME_S N_STEPS CONTROL_HZ TIMEOUT_S <<< "$line"
  RUN_INDEX=$(( RUN_INDEX + 1 ))
  LATER_SIM_S="$(fsub "$LATER_SIM_S" "$END_TIME_S")"
  TIMEOUT_S="${RUN_GRAPH_TIMEOUT_S:-$TIMEOUT_S}"
  LOGS="$OUT/logs/$RUN"
  PARAMS="$OUT/params/$RUN.yaml"
  BAG="$OUT/bags/$RUN"
  mkdir -p "$LOGS" "$OUT/bags"
  echo "[run_graph] run $RUN: $N_STEPS steps, $END_TIME_S s of sim time (timeout $TIMEOUT_S s);" \
       "ROS_DOMAIN_ID=$ROS_DOMAIN_ID; logs $LOGS"
  for attempt in $(seq "$MAX_ATTEMPTS"); do
    run_once
    TOTAL_SIM_S="$(fadd "$TOTAL_SIM_S" "$END_TIME_S")"
    TOTAL_STEPPING_S="$(fadd "$TOTAL_STEPPING_S" "$RUN_STEPPING_S")"
    TOTAL_OVERHEAD_S="$(fadd "$TOTAL_OVERHEAD_S" "$(fsub "$RUN_WALL_S" "$RUN_STEPPING_S")")"
    # The logger records only what arrives after its subscriptions matched a publisher; when
    # DDS discovery between the logger and the controller (started last) is slow, the lockstep
    # can start before it and the bag lacks the first steps. The lockstep is deterministic, so
    # the run is repeated and gives the same numbers; the incomplete attempt is kept aside.
    if [ "$RUN_FAILED" = 1 ] || [ ! -f "$BAG/metadata.yaml" ] || \
        recording_complete "$BAG" "$N_STEPS" "$CONTROL_HZ"; then
      break
    fi
    if [ "$attempt" = "$MAX_ATTEMPTS" ]; then
      echo "run_graph: run $RUN: the bag is incomplete after $MAX_ATTEMPTS attempts" >&2
      RUN_FAILED=1
      break
    fi
    aside="$LOGS/attempt_$attempt"
    mkdir -p "$aside"
    mv "$LOGS"/*.log "$LOGS"/*.pid "$aside"/
    mv "$BAG" "$aside/bag"
    echo "[run_graph] run $RUN: the recorder missed steps; running it" \
         "again (attempt $(( attempt + 1 )) of $MAX_ATTEMPTS; attempt $attempt kept in $aside)"
  done
  if [ "$RUN_FAILED" = 1 ]; then
    FAILED=1
    echo "[run_graph] run $RUN FAILED" >&2
  fi
  if [ -f "$BAG/metadata.yaml" ]; then
    BAGS+=("$BAG")
  fi
done

if [ "${#BAGS[@]}" -eq 0 ]; then
  echo "run_graph: no bag was written" >&2
  exit 1
fi
exe_cmd analyze
ANALYZE_START_S=$EPOCHREALTIME
"${CMD[@]}" "${BAGS[@]}" --out "$OUT" || FAILED=1
END_S=$EPOCHREALTIME
WALL_S="$(fsub "$END_S" "$EXPERIMENT_START_S")"
ANALYZE_S="$(fsub "$END_S" "$ANALYZE_START_S")"
echo "[run_graph] ${#RUN_LINES[@]} run(s): $(fmt1 "$TOTAL_SIM_S") s of sim time in" \
     "$(fmt1 "$WALL_S") s of wall time (real-time factor" \
     "$(fmt2 "$(fdiv "$TOTAL_SIM_S" "$WALL_S" 0)") overall): lockstep $(fmt1 "$TOTAL_STEPPING_S") s" \
     "(real-time factor $(fmt2 "$(fdiv "$TOTAL_SIM_S" "$TOTAL_STEPPING_S" 0)")), analyze" \
     "$(fmt1 "$ANALYZE_S") s, the rest (process start-up, discovery, parameter files, bag" \
     "checks, shutdown) $(fmt1 "$(fsub "$(fsub "$WALL_S" "$TOTAL_STEPPING_S")" "$ANALYZE_S")") s"
exit "$FAILED"
