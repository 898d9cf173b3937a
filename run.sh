#!/usr/bin/env bash
# The main job. Runs setup first, so this is the only command needed on a fresh machine.
# Current scope: the plant node alone in sim time, as fast as it can, with the fault of case 3
# for 100 s of plant time, held by its no-command policy; it prints a summary when done.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
cd "$root"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 1 + $$ % 100 ))}
exec "$root/ros_ws/install/manip_plant/lib/manip_plant/plant_node" \
  --ros-args --params-file ros_ws/install/manip_plant/share/manip_plant/config/plant.yaml \
  -p sim_time:=true -p real_time_factor:=0.0 -p duration:=100.0 -p fault_case:=3
