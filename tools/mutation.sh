#!/usr/bin/env bash
# Mutation testing of the core modules with mutmut 3 (configuration: [mutmut] in setup.cfg;
# what it means and the last measured score: docs/mutation.md). Not part of the default test
# run: it takes minutes. Run from anywhere; it works in the repository root.
#
#   tools/mutation.sh                 # fresh run, one worker, fails below 90 % killed
#   JOBS=2 tools/mutation.sh          # more workers (only on an otherwise idle machine)
#   KEEP=1 tools/mutation.sh          # reuse mutants/ (mutmut re-tests only what changed)
#   MIN_SCORE=95 tools/mutation.sh    # another threshold, in percent
#
# Extra arguments go to `mutmut run` (for example mutant names or globs to re-test).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="$ROOT/.venv"
JOBS="${JOBS:-1}"
MIN_SCORE="${MIN_SCORE:-90}"

# The mutated tests are pure (no DDS), but keep any ROS traffic on this machine anyway.
export AMENT_PREFIX_PATH="$VENV"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-95}"
# mutmut runs a mutant's tests in the order of a Python set: fix it, so runs compare.
export PYTHONHASHSEED=0

# One mutmut run at a time on this machine (they share mutants/ and two cores).
exec 9>"${TMPDIR:-/tmp}/quad_smc_nn-mutmut.lock"
if ! flock -n 9; then
  echo 'mutation.sh: another mutmut run holds the lock; try again when it is done' >&2
  exit 2
fi

if [ "${KEEP:-0}" != 1 ]; then
  # A fresh run: every mutant tested again, so the score and the time are the whole story.
  rm -rf mutants
fi

start=$(date +%s)
rc=0
"$VENV/bin/mutmut" run --max-children "$JOBS" "$@" || rc=$?
elapsed=$(( $(date +%s) - start ))
if [ "$rc" -ne 0 ]; then
  echo "mutation.sh: mutmut run failed (exit $rc)" >&2
  exit "$rc"
fi

"$VENV/bin/mutmut" export-cicd-stats >/dev/null
echo
echo 'Mutants not killed (mutmut results):'
"$VENV/bin/mutmut" results
echo
"$VENV/bin/python" - "$MIN_SCORE" "$elapsed" "$JOBS" <<'EOF'
import json
import sys

minimum, elapsed, jobs = float(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
with open('mutants/mutmut-cicd-stats.json', encoding='utf-8') as f:
    stats = json.load(f)
killed, total = stats['killed'], stats['total']
score = 100.0 * killed / total if total else 0.0
others = ', '.join(f'{k.replace("_", " ")} {v}' for k, v in stats.items()
                   if k not in ('killed', 'total') and v)
print(f'mutation score: {killed} killed / {total} mutants = {score:.1f} % '
      f'({others or "none left"}); {elapsed // 60} min {elapsed % 60} s with {jobs} worker(s)')
if score < minimum:
    print(f'mutation.sh: the score is below {minimum:g} %', file=sys.stderr)
    sys.exit(1)
EOF
