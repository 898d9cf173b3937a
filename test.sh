#!/usr/bin/env bash
# The tests: unit tests of every package (ros_ws/src/*/test) and the system tests (tests/).
# Runs setup first, so this is the only command needed on a fresh machine. Extra arguments go
# to pytest (e.g. ./test.sh -k relay).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
cd "$root"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
# A domain of our own (1..100) so two runs on one machine never hear each other, loopback
# discovery only, and UDP instead of shared memory (stale SHM segments of a killed process
# must not break a test run).
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( 1 + $$ % 100 ))}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export FASTDDS_BUILTIN_TRANSPORTS=${FASTDDS_BUILTIN_TRANSPORTS:-UDPv4}
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID transports=$FASTDDS_BUILTIN_TRANSPORTS"
exec python -m pytest -p no:cacheprovider ros_ws/src/*/test tests "$@"
