#!/usr/bin/env bash
# The main job of balancebot: set up (first time only), then balance the robot once, headless.
#   scripts/demo.sh [OUT_DIR] [extra balance.py options]
# Default scenario: LQR + Kalman filter, released at 0.15 rad, 10 s of sim time in lockstep.
# Leaves in OUT_DIR (default out/): run/ (the recording: a bag folder, run/run.mcap + metadata.yaml), run.png (the plot),
# summary.txt and summary.json (the figures). Exit status: that of scripts/balance.py.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="${1:-$ROOT/out}"
[ $# -gt 0 ] && shift
"$ROOT/scripts/setup.sh"
set +u
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
set -u
mkdir -p "$OUT"
set +e
python "$ROOT/scripts/balance.py" \
  --controller lqr --estimator kalman --initial-tilt 0.15 --duration 10 --lockstep \
  --record "$OUT/run.mcap" --plot "$OUT/run.png" --summary-json "$OUT/summary.json" \
  --summary-text "$OUT/summary.txt" --log-dir "$OUT/logs" "$@"
status=$?
set -e
echo "demo: recording $OUT/run/ (ros2 bag info $OUT/run), plot $OUT/run.png, summary $OUT/summary.txt (exit status $status)"
exit "$status"
