# Source this file (bash): activates the venv and the colcon install space of ros_ws.
# Sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless the caller already chose one.
_ftc_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck disable=SC1091
source "$_ftc_root/.venv/bin/activate"
# colcon's setup scripts read unset variables; keep them quiet under `set -u`.
_ftc_nounset=$([[ $- == *u* ]] && echo 1 || true)
set +u
# shellcheck disable=SC1091
source "$_ftc_root/ros_ws/install/setup.bash"
[ -n "$_ftc_nounset" ] && set -u
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export FTC_ROOT=$_ftc_root
# the analysis command-line tools (ftc-sim, ...) as plain commands
export PATH="$_ftc_root/ros_ws/install/ftc_bringup/lib/ftc_bringup:$PATH"
unset _ftc_root _ftc_nounset
