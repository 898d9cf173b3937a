#!/usr/bin/env bash
# The main job. Runs setup first, so this is the only command needed on a fresh machine.
#   ./run.sh                  the paper's experiments through the ROS graph (17 scenarios of
#                             share/ftc_bringup/scenarios/paper, each plant, relay, observer,
#                             controller and recorder in its own process, lockstep sim time),
#                             then ftc-report: results/<date-time>/{<scenario>/bag, metrics.json,
#                             figures/, report.md}; prints Table 1 beside the paper's.
#   ./run.sh SCENARIO.yaml    one scenario (or several) the same way.
# Extra ftc-run options go after the scenarios, e.g. ./run.sh --set network.delay=0.2
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
cd "$root"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 1 + $$ % 100 ))}
# rclpy's EventsExecutor (driven by spin_once) halves each node's CPU: 1.6x the lockstep speed
export FTC_EXECUTOR=${FTC_EXECUTOR:-events}
# UDP only: a killed process's stale shared-memory segments cannot disturb the run
export FASTDDS_BUILTIN_TRANSPORTS=${FASTDDS_BUILTIN_TRANSPORTS:-UDPv4}
start=$(date +%s)
ftc-run --jobs "${FTC_JOBS:-2}" "$@"
echo "run.sh: $(( $(date +%s) - start )) s wall"
