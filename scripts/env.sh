# Source this file (bash) for a shell in which `ros2 run bb_control lqr_node` and
# `ros2 topic echo /tilt` work:      source scripts/env.sh
# It activates .venv, sources the colcon workspace and keeps DDS discovery on this machine
# unless you have chosen a range yourself (see README: "Across machines").
_bb_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "$_bb_root/ros2_ws/install/setup.bash" ]; then
  echo "balancebot: not set up yet, run $_bb_root/scripts/setup.sh first" >&2
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "${BB_VENV:-$_bb_root/.venv}/bin/activate"
# shellcheck disable=SC1091
source "$_bb_root/ros2_ws/install/setup.bash"
# The message packages installed as wheels live in the venv's ament index.
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$VIRTUAL_ENV:"*) ;;
  *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VIRTUAL_ENV" ;;
esac
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
unset _bb_root
