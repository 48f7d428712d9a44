# Source this file (bash) for a shell in which `ros2 run bb_control lqr_node` and
# `ros2 topic echo /tilt` work:      source scripts/env.sh
# It activates .venv, sources the colcon workspace, keeps DDS discovery on this machine
# unless you have chosen a range yourself (see README: "Across machines") and makes it fast
# (the workspace's Fast DDS profile, docs/discovery.md).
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
# Fast DDS discovery timings for one machine (docs/discovery.md), unless you chose a profile file
# yourself or switched it off with BB_DDS_PROFILE=off. The same rule as the launcher's and the
# tests' (bb_common.graph_env.dds_profile_env).
if [ "${BB_DDS_PROFILE:-on}" = off ]; then
  case "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" in
    */bb_common/config/fastdds.xml) unset FASTRTPS_DEFAULT_PROFILES_FILE ;;
  esac
elif [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ]; then
  _bb_profile="$_bb_root/ros2_ws/install/bb_common/share/bb_common/config/fastdds.xml"
  [ -f "$_bb_profile" ] || _bb_profile="$_bb_root/ros2_ws/src/bb_common/config/fastdds.xml"
  export FASTRTPS_DEFAULT_PROFILES_FILE="$_bb_profile"
  unset _bb_profile
fi
unset _bb_root
