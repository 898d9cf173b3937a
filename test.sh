#!/usr/bin/env bash
# The tests: unit tests of every package (ros_ws/src/*/test) and the system tests (tests/).
# Runs setup first, so this is the only command needed on a fresh machine.
#   ./test.sh            everything, on two pytest-xdist workers (FTC_TEST_WORKERS), each in a
#                        ROS domain of its own; the tests marked `wallclock` run one at a time
#                        ahead of the others' CPU, or alone (conftest.py); the 15 slowest are
#                        printed at the end
#   ./test.sh --quick    the edit loop: pure modules and single-node tests, no multi-process
#                        graph and no long simulation (the tests marked neither `graph` nor
#                        `slow`)
# Extra arguments go to pytest (e.g. ./test.sh -k relay, ./test.sh --quick -x).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
cd "$root"
workers=${FTC_TEST_WORKERS:-2}
marker=()
if [ "${1:-}" = "--quick" ]; then
  shift
  marker=(-m "not graph and not slow")
fi
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
# A domain of our own so two runs on one machine never hear each other: a multiple of
# (workers + 1), the workers taking the next ones (conftest.py). At most 101: the UDP ports of a
# higher domain (7400 + 250 d and up) fall in Linux's ephemeral range (32768-60999), where any
# outgoing socket may hold one and a node then discovers nobody (seen once at 151).
# Loopback discovery only, and UDP instead of shared memory (stale SHM segments of a killed
# process must not break a test run).
span=$(( workers + 1 ))
if [ "$span" -gt 50 ]; then
  echo "[test] $workers workers need more ROS domains than the 101 safe ones" >&2
  exit 2
fi
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( span * (1 + $$ % (101 / span - 1)) ))}
if [ "$(( ROS_DOMAIN_ID + workers ))" -gt 101 ]; then
  echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID leaves no room for $workers workers (<= 101)" >&2
  exit 2
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export FASTDDS_BUILTIN_TRANSPORTS=${FASTDDS_BUILTIN_TRANSPORTS:-UDPv4}
FTC_TEST_LOCK_DIR=$(mktemp -d)
export FTC_TEST_LOCK_DIR
trap 'rm -rf "$FTC_TEST_LOCK_DIR"' EXIT
parallel=()
if [ "$workers" -gt 1 ]; then
  # one module a worker at a time: a module's shared recorded run is made once; the units in
  # the order conftest.py gives them (the wallclock tests first, the short ones last)
  parallel=(-n "$workers" --dist loadfile --no-loadscope-reorder)
fi
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID transports=$FASTDDS_BUILTIN_TRANSPORTS workers=$workers"
start=$(date +%s)
status=0
python -m pytest -p no:cacheprovider "${parallel[@]}" --durations=15 "${marker[@]}" \
  ros_ws/src/*/test tests "$@" || status=$?
echo "[test] pytest took $(( $(date +%s) - start )) s"
exit $status
