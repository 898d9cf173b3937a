#!/usr/bin/env bash
# The main job. Runs setup first, so this is the only command needed on a fresh machine.
# Current scope (the ROS-graph version with recording and reports is the next step):
#   1. the paper's control experiment (fault case 3, Table 1) and its delayed variants in the
#      reference simulation, which uses the same pure modules as the nodes: prints the table;
#   2. the plant node alone in sim time with the fault of case 3 for 100 s (a smoke run of
#      the ROS side), which prints its summary.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
cd "$root"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 1 + $$ % 100 ))}
mkdir -p results
ftc-sim table --out results/table1.json
"$root/ros_ws/install/manip_plant/lib/manip_plant/plant_node" --ros-args \
  --params-file ros_ws/install/manip_plant/share/manip_plant/config/plant.yaml \
  -p sim_time:=true -p real_time_factor:=0.0 -p duration:=100.0 -p fault_case:=3
