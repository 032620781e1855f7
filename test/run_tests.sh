#!/usr/bin/env bash
# Runs the whole suite with an isolated ROS graph; fails on failures and on "no tests" (exit 5).
set -uo pipefail
PY=${1:-python3}
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 100 ))}
export ROS_LOG_DIR=${ROS_LOG_DIR:-$(mktemp -d)}
export RCUTILS_LOGGING_USE_STDOUT=0
"$PY" -m pytest -q test "${@:2}"
rc=$?
if [ "$rc" -eq 5 ]; then echo "pytest collected no tests: failing" >&2; exit 1; fi
exit "$rc"
