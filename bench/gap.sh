#!/usr/bin/env bash
# One arm of the occlusion gap (issue 30): LeRobot ACT from random weights on one task and
# input set, trained on scripted-expert demonstrations from sampled layouts the scorer never
# uses, frames re-rendered from the stored states, scored over the look's init states, a row
# on the task's experiment board with its recipe, dataset hash, training steps and wall time.
#
#   bench/gap.sh --task STEM --inputs two|three|twin [--look lite|libero] [--out DIR]
#                [--demos N] [--minutes M] [--steps N] [--size PX] [--episodes N] ...
#
#   two:   agent view + wrist;  three: + the task's best fixed ring view (suite.json);
#   twin:  agent view + wrist on the task's unoccluded twin (tasks/twins/, twin-lite/STEM).
# Every step is skipped when its output is there: rerun the same command to resume. The
# log is OUT/<look suite>/STEM/<inputs>/gap.log; the gap table of everything under OUT:
#   python tools/gap_table.py OUT --out leaderboard/gap
# Defaults (bench/gap.py's Recipe): 100 demos, 64 px, 3000 training steps on one thread
# (about 55 min on a quiet core; a fixed count, so a busy machine trains the same model),
# 50 episodes. One arm at a time per core, in the background, niced:
#   nohup nice -n 19 bench/gap.sh --task scene2_bowl --inputs two > /dev/null 2>&1 &
# Tiny end-to-end check (2026-12-25, 2-core VM under load: see the README's section):
#   nice -n 19 bench/gap.sh --task scene2_bowl --inputs two --out out/gap-tiny \
#     --demos 2 --holdout 0 --steps 3 --minutes 5 --episodes 2
# (then --inputs three and --inputs twin with the same options, then tools/gap_table.py)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export PYTHONWARNINGS=ignore OMP_NUM_THREADS=${THREADS:-1} MKL_NUM_THREADS=${THREADS:-1} HF_HUB_OFFLINE=1
exec "$PY" bench/gap.py "$@"
