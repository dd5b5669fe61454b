#!/usr/bin/env bash
# One entry point for a fresh machine: creates .venv on first use (pinned wheels from PyPI,
# no apt ROS needed), then runs what you ask for.
#
#   scripts/run.sh experiment [args]   the paper's ramp test, compensation ON vs OFF
#   scripts/run.sh test [pytest args]  the whole test suite (what CI runs), two workers per core
#   scripts/run.sh campaign run|report|tune|plan ...   campaigns of many runs (docs/campaigns.md)
#   scripts/run.sh bench NAME          a benchmark script from benchmarks/ (core, controller, plant,
#                                      odometry, revision, gyro_bias, teardown, soak, flood, garbage)
#   scripts/run.sh python ARGS         the project's interpreter with the ROS environment set
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${DUAXEL_VENV:-$ROOT/.venv}"
PYTHON_BOOT="${PYTHON:-$(command -v python3.11 || command -v python3)}"

ensure_venv() {
  local stamp="$VENV/.duaxel-requirements"
  local want
  want="$(cat "$ROOT/requirements.txt" "$ROOT/constraints.txt" | sha256sum | cut -d' ' -f1)"
  if [ -x "$VENV/bin/python" ] && [ "$(cat "$stamp" 2>/dev/null)" = "$want" ]; then
    return
  fi
  # A venv made by another interpreter cannot be updated in place (`venv` over it breaks it):
  # start afresh.
  if [ -f "$VENV/pyvenv.cfg" ] && ! "$VENV/bin/python" -c 'import sys' 2>/dev/null; then
    rm -rf "$VENV"
  fi
  if [ -f "$VENV/pyvenv.cfg" ] && [ "$("$VENV/bin/python" -c 'import sys; print(sys._base_executable)' 2>/dev/null)" != "$("$PYTHON_BOOT" -c 'import sys; print(sys._base_executable)')" ]; then
    rm -rf "$VENV"
  fi
  echo "[duaxel] setting up $VENV (first run: downloads the pinned ROS 2 Jazzy wheels, ~1 min)" >&2
  "$PYTHON_BOOT" -m venv "$VENV"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet -r "$ROOT/requirements.txt" -c "$ROOT/constraints.txt"
  write_underlay_setup
  echo "$want" > "$stamp"
}

write_underlay_setup() {
  # The venv as a ROS underlay, as /opt/ros/jazzy is one: colcon takes an AMENT_PREFIX_PATH
  # entry with local_setup.* files into the workspace's install/setup.bash (no "doesn't contain
  # any 'local_setup.*' files" warning), and sourcing that puts the venv's wheels and python on
  # the paths.
  local file
  for file in local_setup.sh local_setup.bash; do
    cat > "$VENV/$file" <<SETUP
# The pinned ROS 2 Jazzy wheels of this venv as an underlay (written by duaxel_control's run.sh).
case ":\${AMENT_PREFIX_PATH:-}:" in
  *":$VENV:"*) ;;
  *) export AMENT_PREFIX_PATH="$VENV\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}" ;;
esac
case ":\${PATH:-}:" in
  *":$VENV/bin:"*) ;;
  *) export PATH="$VENV/bin\${PATH:+:\$PATH}" ;;
esac
SETUP
  done
}

ros_env() {
  # DDS traffic never leaves loopback; each run gets its own domain unless the caller set one.
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}"
  export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"
  export MPLBACKEND=Agg
}

cmd="${1:-}"
[ $# -gt 0 ] && shift
case "$cmd" in
  experiment)
    ensure_venv; ros_env
    exec "$VENV/bin/python" -m duaxel_control.sim.experiment "$@" ;;
  campaign)
    ensure_venv; ros_env
    exec "$VENV/bin/python" -m duaxel_control.campaign.cli "$@" ;;
  test)
    ensure_venv; ros_env
    cd "$ROOT"
    # Two test workers per core, at most 8 (many tests wait on the processes they start);
    # DUAXEL_TEST_WORKERS sets another count (0: none), as do the arguments (-n N, -p no:xdist).
    # A test module runs on one worker: its tests share the closed-loop runs it caches.
    workers="${DUAXEL_TEST_WORKERS:-$(( 2 * $(nproc) ))}"
    [ "$workers" -gt 8 ] && workers=8
    parallel=(-n "$workers" --dist loadfile)
    for arg in "$@"; do
      case "$arg" in -n|-n*|--numprocesses*|no:xdist) parallel=() ;; esac
    done
    # The compiled kernels first, once: the workers would otherwise each compile them.
    "$VENV/bin/python" -c 'import duaxel_control.controller_runtime'
    exec "$VENV/bin/python" -m pytest "${parallel[@]}" "$@" ;;
  bench)
    ensure_venv; ros_env
    name="${1:?usage: scripts/run.sh bench core|controller|plant|odometry|revision|gyro_bias|teardown|soak|flood|garbage}"; shift
    exec "$VENV/bin/python" "$ROOT/benchmarks/bench_${name}.py" "$@" ;;
  python)
    ensure_venv; ros_env
    exec "$VENV/bin/python" "$@" ;;
  *)
    sed -n '2,12p' "$0" >&2; exit 2 ;;
esac
