#!/usr/bin/env bash
# The first end-to-end experiment, on a CPU: scripted demonstrations for the six tasks,
# ring replay, the three reference policies trained with the tiny config, each scored
# on the six tasks, and the table built on an experiment board.
#
#   bench/tiny_experiment.sh [OUT_DIR] [DEMOS_PER_TASK] [SCORE_EPISODES]
#
# Demonstrations start from freshly sampled init states (--init sampled, seeds from 1000),
# so the scored episodes (the suite's fixed init states 0..N-1) are not training states.
set -euo pipefail
OUT=${1:-out/experiment}
DEMOS=${2:-10}
EPISODES=${3:-5}
TOK_STEPS=${TOK_STEPS:-600}
WORLD_STEPS=${WORLD_STEPS:-300}
ACTION_STEPS=${ACTION_STEPS:-600}
THREADS=${THREADS:-2}
OCC=${OCC:-.venv/bin/occbench}
TASKS="scene1_bowl scene2_bowl scene4_drawer scene4_wine scene7_mug scene8_moka"
export PYTHONWARNINGS=ignore
mkdir -p "$OUT"
stamp() { echo "[$(date +%H:%M:%S)] $*"; }

datasets=()
for task in $TASKS; do
  if [ ! -d "$OUT/data/$task" ]; then
    stamp "collect $task"
    $OCC collect --task "$task" --device scripted --episodes "$DEMOS" --init sampled \
      --seed 1000 --view none --out "$OUT/data/$task"
  fi
  if [ ! -d "$OUT/ring/$task" ]; then
    stamp "replay $task"
    $OCC replay "$OUT/data/$task" --cameras ring --workers 2 --verify --resume \
      --out "$OUT/ring/$task"
  fi
  datasets+=(--dataset "$OUT/ring/$task")
done

if [ ! -f "$OUT/ckpt/tokenizer/vq.safetensors" ]; then
  stamp "train tokenizer"
  $OCC train --policy univiewvla "${datasets[@]}" --stage tokenizer --steps "$TOK_STEPS" \
    --threads "$THREADS" --codes-cache "$OUT/codes" --out "$OUT/ckpt/tokenizer"
fi
for policy in two_camera three_camera univiewvla; do
  ck="$OUT/ckpt/$policy"
  if ! grep -q '"action"' "$ck/training.json" 2>/dev/null; then
    stamp "train $policy world"
    $OCC train --policy "$policy" "${datasets[@]}" --stage world --init "$OUT/ckpt/tokenizer" \
      --steps "$WORLD_STEPS" --threads "$THREADS" --codes-cache "$OUT/codes" --out "$ck"
    stamp "train $policy action"
    $OCC train --policy "$policy" "${datasets[@]}" --stage action --steps "$ACTION_STEPS" \
      --threads "$THREADS" --codes-cache "$OUT/codes" --out "$ck"
  fi
  if [ ! -f "$OUT/score/$policy/summary.json" ]; then
    stamp "score $policy"
    $OCC score --policy "$policy" --policy-arg checkpoint="$ck" --suite occlusion \
      --episodes "$EPISODES" --workers 2 --resume --out "$OUT/score/$policy"
  fi
  $OCC leaderboard add "$OUT/score/$policy" --root "$OUT/board" --episodes "$EPISODES" \
    --name "$policy (tiny, CPU)"
done
$OCC leaderboard build --root "$OUT/board"
stamp "done: $OUT/board/README.md"
