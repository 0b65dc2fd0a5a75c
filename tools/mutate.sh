#!/usr/bin/env bash
# `make mutate`: mutmut over the modules that decide a score (tools/mutmut.cfg), in a scratch
# copy of the tree. MUTANTS: mutant-name globs to run (default: all of them, for hours on 2
# cores); MUTATE_BUDGET_S: stop after that many seconds (default 3600); MUTATE_DIR: the copy.
# Results stay in the copy: `cd $MUTATE_DIR && mutmut results` / `mutmut show NAME`.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
work=${MUTATE_DIR:-/tmp/occbench-mutate}
budget=${MUTATE_BUDGET_S:-3600}
mutmut=$root/.venv/bin/mutmut
test -x "$mutmut" || { echo "mutmut is not installed: make setup (the dev extra has it)"; exit 2; }
mkdir -p "$work"
# tracked and new files as they are in the working tree; mutmut's own state (mutants/) is kept
git ls-files -z -co --exclude-standard | xargs -0 cp --parents -a -t "$work/" 2>/dev/null || true
cp tools/mutmut.cfg "$work/setup.cfg"
cd "$work"
set +e
# shellcheck disable=SC2086
timeout --signal=INT "$budget" "$mutmut" run --max-children "${MUTATE_JOBS:-2}" ${MUTANTS:-}
code=$?
set -e
"$mutmut" results > results.txt || true
echo "surviving mutants: $(grep -c ': survived' results.txt || true) (list: $work/results.txt)"
[ "$code" = 124 ] && echo "stopped after ${budget}s (MUTATE_BUDGET_S); run again to go on"
exit 0
