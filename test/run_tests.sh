#!/usr/bin/env bash
# Runs the suite with an isolated ROS graph; fails on failures and on "no tests" (exit 5).
# Usage: test/run_tests.sh [PYTHON] [PYTEST ARGS...]   e.g. test/run_tests.sh .venv/bin/python test/ros -x
# Without a path among the arguments the whole of test/ runs.
# SRMS_TEST_TIME_FACTOR (default 1) scales every deadline of the ROS tests (test/ros/ros_helpers.py),
# e.g. SRMS_TEST_TIME_FACTOR=3 on a slow or loaded machine; no test asserts on wall time. Each test
# fails after the pytest-timeout of setup.cfg (600 s; --timeout N overrides it).
set -uo pipefail
PY=${1:-python3}
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 100 ))}
export ROS_LOG_DIR=${ROS_LOG_DIR:-$(mktemp -d)}
export RCUTILS_LOGGING_USE_STDOUT=0
args=("${@:2}")
paths=test
for a in "${args[@]}"; do
  case "$a" in test|test/*|./test|./test/*) paths= ;; esac
done
"$PY" -m pytest -q $paths "${args[@]}"
rc=$?
if [ "$rc" -eq 5 ]; then echo "pytest collected no tests: failing" >&2; exit 1; fi
exit "$rc"
