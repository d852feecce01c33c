#!/usr/bin/env bash
# Set up .venv, then run the test suite with ROS traffic kept on this machine.
# Arguments are passed to pytest (e.g. ./run_tests.sh -k flake8 -x); without any, the
# example plugins' tests run after the suite (examples/run_tests.sh).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$ROOT"
./setup.sh

VENV="$ROOT/.venv"
# Network rule: DDS discovery stays on loopback; each run gets its own domain (1-101).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ + RANDOM) % 101 + 1 ))}"
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$VENV:"*) ;;
  *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VENV" ;;
esac
echo "run_tests.sh: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"

# The live view's tests use Foxglove's own client and decoders (npm, pinned by the lock).
CLIENT="$ROOT/test/live_client"
if ! cmp -s "$CLIENT/package-lock.json" "$CLIENT/node_modules/.installed-lock" 2>/dev/null; then
  echo 'run_tests.sh: installing the live view test client (npm ci in test/live_client)'
  (cd "$CLIENT" && npm ci --no-audit --no-fund --loglevel=error >/dev/null)
  cp "$CLIENT/package-lock.json" "$CLIENT/node_modules/.installed-lock"
fi

rc=0
"$VENV/bin/python" -m pytest "$@" || rc=$?
if [ "$rc" -eq 5 ]; then
  echo 'run_tests.sh: pytest collected no tests; that is a failure' >&2
  exit 1
fi
# The whole suite (no arguments): then each example plugin, installed as a user's package.
if [ "$#" -eq 0 ]; then
  examples/run_tests.sh || { one=$?; [ "$rc" -ne 0 ] || rc="$one"; }
fi
exit "$rc"
