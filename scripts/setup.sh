#!/usr/bin/env bash
# One-time (and idempotent) set-up of balancebot from a clean clone:
#   1. a virtual environment .venv with every dependency pinned in requirements.txt
#      (ROS 2 Jazzy rclpy + Fast DDS wheels, PyBullet, numpy, scipy, ...), and the project's
#      small ros2 command (tools/bb_ros2cli) for pip installs;
#   2. the ROS 2 workspace ros2_ws built with colcon (--symlink-install).
# A second run reinstalls nothing that is up to date: each step is skipped while the hash of its
# inputs matches the one recorded when it last succeeded.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${BB_VENV:-$ROOT/.venv}"
PYTHON="${BB_PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3

log() { printf '[setup] %s\n' "$*" >&2; }

hash_of() {  # hash of the named files' contents and paths (missing files count as empty)
  (cd "$ROOT" && for f in "$@"; do printf '%s\n' "$f"; cat "$f" 2>/dev/null || true; done) \
    | sha256sum | cut -d' ' -f1
}

# 1. The virtual environment.
if [ ! -x "$VENV/bin/python" ]; then
  ver=$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
  [ "$ver" = "3.11" ] || { log "Python 3.11 is required (the ROS 2 wheels are cp311); found $ver"; exit 1; }
  log "creating $VENV"
  "$PYTHON" -m venv "$VENV"
fi
cli_files=""
if [ -d "$ROOT/tools/bb_ros2cli" ]; then
  cli_files=$(cd "$ROOT" && find tools/bb_ros2cli -maxdepth 1 \( -name pyproject.toml -o -name setup.py -o -name setup.cfg \) | sort)
fi
deps_hash=$(hash_of requirements.txt $cli_files)
if [ "$(cat "$VENV/.bb-deps-hash" 2>/dev/null)" != "$deps_hash" ]; then
  log "installing pinned dependencies (requirements.txt)"
  "$VENV/bin/python" -m pip install --disable-pip-version-check -q -r "$ROOT/requirements.txt"
  if [ -d "$ROOT/tools/bb_ros2cli" ]; then
    log "installing the ros2 command (tools/bb_ros2cli)"
    "$VENV/bin/python" -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation -e "$ROOT/tools/bb_ros2cli"
  fi
  echo "$deps_hash" > "$VENV/.bb-deps-hash"
else
  log "dependencies up to date"
fi

# 2. The workspace. With --symlink-install, edits to Python sources and config files need no
# rebuild; only package manifests, setup files and new files do.
ws="$ROOT/ros2_ws"
build_inputs=$(cd "$ROOT" && find ros2_ws/src \( -name package.xml -o -name setup.py -o -name setup.cfg \
  -o -path '*/config/*' -o -path '*/resource/*' \) -type f | sort)
build_hash=$(hash_of $build_inputs)
if [ "$(cat "$ws/install/.bb-build-hash" 2>/dev/null)" != "$build_hash" ] || [ ! -f "$ws/install/setup.bash" ]; then
  log "building ros2_ws (colcon build --symlink-install)"
  (
    cd "$ws"
    export PATH="$VENV/bin:$PATH"
    exec 9>"$ws/.colcon.lock"; flock 9
    colcon --log-base log build --symlink-install --event-handlers console_direct- summary+ >&2
  )
  echo "$build_hash" > "$ws/install/.bb-build-hash"
else
  log "workspace up to date"
fi
