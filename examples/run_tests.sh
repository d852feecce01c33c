#!/usr/bin/env bash
# Install each example plugin in examples/ as a user's package is installed (pip, with its
# own metadata and entry points), into a folder of its own on PYTHONPATH rather than into
# .venv (the package's own suite sees the package alone), and run its tests there.
# Called by ../run_tests.sh after the package's suite; needs ../setup.sh to have run.
# Arguments are passed to pytest.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
cd "$ROOT"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ + RANDOM) % 101 + 1 ))}"
NOISE='is ignored: it is neither a file nor a directory'

rc=0
for example in examples/*/; do
  name="$(basename "$example")"
  target="$VENV/examples/$name"
  rm -rf "$target"
  log="$(mktemp)"
  if ! "$VENV/bin/python" -m pip --disable-pip-version-check install -q --no-deps \
      --no-build-isolation --target "$target" "$example" >"$log" 2>&1; then
    grep -v -e "$NOISE" -e '^$' "$log" >&2 || true
    echo "examples/run_tests.sh: FAILED to install $example" >&2
    exit 1
  fi
  rm -f "$log"
  echo "examples/run_tests.sh: $name installed into $target; its tests:"
  one=0
  PYTHONPATH="$target${PYTHONPATH:+:$PYTHONPATH}" "$VENV/bin/python" -m pytest \
    "$example/tests" "$@" || one=$?
  if [ "$one" -eq 5 ]; then
    echo "examples/run_tests.sh: $name: pytest collected no tests; that is a failure" >&2
    one=1
  fi
  [ "$one" -eq 0 ] || rc="$one"
done
exit "$rc"
