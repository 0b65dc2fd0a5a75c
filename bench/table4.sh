#!/usr/bin/env bash
# The paper's Table 4 as one command: scripted demonstrations per task, ring replay, the
# three reference policies trained (one shared VQ/FAST tokenizer), four rows scored on the
# six occlusion tasks, an experiment board, and table4.md with the rows in the paper's
# order beside the paper's numbers.
#
#   bench/table4.sh [--out DIR] [--demos N] [--episodes N] [--config tiny|base]
#                   [--nproc N] [--device cpu|cuda] [--frames video|render]
#                   [--tok-steps N] [--world-steps N] [--action-steps N]
#                   [--workers N] [--threads N] [--tasks "t1 t2 ..."]
#
# Defaults are the paper's: 60 demonstrations per task, 50 scored episodes, the base
# config (Stage 1 30K steps, Stage 2 24K, global batch 8, cosine 8e-5 -> 5e-6). Tiny on
# a CPU (2026-12-15, two tasks, one thread, a 2-core VM under load 13: 35 min, of which
# collect + replay 9, training 22, scoring 4.5; every cell 0%, a pipeline check):
#   bench/table4.sh --out out/table4-tiny --demos 2 --episodes 1 --config tiny \
#     --tok-steps 150 --world-steps 30 --action-steps 60 --workers 1 --threads 1 \
#     --tasks "scene2_bowl scene8_moka" --frames video
# Full on a GPU machine with 8 GPUs (torchrun splits the global batch over the ranks):
#   bench/table4.sh --out out/table4 --config base --nproc 8 --device cuda --workers 16
#
# Rows: Two-Camera Policy (agent view + wrist); Three-Camera Policy (plus a physical ring
# camera: each task's best fixed view where tasks/occlusion/suite.json records one, trained
# with --side-view manual and scored with side_view=manual, else ring_120 for both);
# UniviewVLA (Manual) (the generated view fixed to the same camera); UniviewVLA (Entropy)
# (views=auto, re-selected every 30 steps). Training frames are re-rendered from the stored
# states (--frames render, occbench train's default); --frames video decodes the h264 mp4s.
# Demonstrations start from freshly sampled init states (--init sampled, seeds from
# 1000), so the scored episodes (the suite's fixed init states 0..N-1) are not training
# states. Every step is skipped when its output is already there (rerun to resume).
set -euo pipefail
OUT=out/table4
DEMOS=60
EPISODES=50
CONFIG=base
NPROC=1
DEVICE=cpu
FRAMES=render
TOK_STEPS=""
WORLD_STEPS=""
ACTION_STEPS=""
WORKERS=2
THREADS=2
TASKS="scene1_bowl scene2_bowl scene4_drawer scene4_wine scene7_mug scene8_moka"
while [ $# -gt 0 ]; do
  case "$1" in
    --out) OUT=$2 ;;
    --demos) DEMOS=$2 ;;
    --episodes) EPISODES=$2 ;;
    --config) CONFIG=$2 ;;
    --nproc) NPROC=$2 ;;
    --device) DEVICE=$2 ;;
    --frames) FRAMES=$2 ;;
    --tok-steps) TOK_STEPS=$2 ;;
    --world-steps) WORLD_STEPS=$2 ;;
    --action-steps) ACTION_STEPS=$2 ;;
    --workers) WORKERS=$2 ;;
    --threads) THREADS=$2 ;;
    --tasks) TASKS=$2 ;;
    -h|--help) sed -n '2,30p' "$0"; exit 0 ;;
    *) echo "table4.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
  [ $# -ge 2 ] || { echo "table4.sh: $1 needs a value" >&2; exit 2; }
  shift 2
done
for n in "$DEMOS" "$EPISODES" "$NPROC" "$WORKERS" "$THREADS" $TOK_STEPS $WORLD_STEPS $ACTION_STEPS; do
  case "$n" in ''|*[!0-9]*|0) echo "table4.sh: counts must be positive integers, got '$n'" >&2; exit 2 ;; esac
done
case "$CONFIG" in tiny|base) ;; *) echo "table4.sh: --config is tiny or base" >&2; exit 2 ;; esac
case "$FRAMES" in video|render) ;; *) echo "table4.sh: --frames is video or render" >&2; exit 2 ;; esac

PY=${PY:-.venv/bin/python}
OCC=${OCC:-.venv/bin/occbench}
if [ "$NPROC" -gt 1 ]; then
  TRAIN=("$(dirname "$PY")/torchrun" --standalone --nproc_per_node="$NPROC" -m occbench.cli train)
else
  TRAIN=("$OCC" train)
fi
export PYTHONWARNINGS=ignore
mkdir -p "$OUT"
stamp() { echo "[$(date +%H:%M:%S)] $*"; }
steps() { [ -n "$1" ] && echo --steps "$1" || true; }
common=(--config "$CONFIG" --device "$DEVICE" --threads "$THREADS" --frames "$FRAMES"
        --codes-cache "$OUT/codes")

# the per-task best fixed view, where the suite records one
if $PY -c 'import sys; from occbench.best_view import best_views; sys.exit(0 if best_views() else 1)' 2>/dev/null; then
  TRAIN_SIDE=(--side-view manual); SIDE=(--policy-arg side_view=manual)
  MANUAL=(--policy-arg views=manual)
  stamp "best fixed views from tasks/occlusion/suite.json"
else
  TRAIN_SIDE=(--side-view ring_120); SIDE=(); MANUAL=(--policy-arg views=ring_120)
  stamp "no best fixed view recorded: ring_120 for every task"
fi

datasets=()
for task in $TASKS; do
  if [ ! -d "$OUT/data/$task" ]; then
    stamp "collect $task ($DEMOS demonstrations)"
    $OCC collect --task "$task" --device scripted --episodes "$DEMOS" --init sampled \
      --seed 1000 --view none --out "$OUT/data/$task"
  fi
  if [ ! -f "$OUT/ring/$task/meta/info.json" ]; then
    stamp "replay $task"
    resume=(); [ -d "$OUT/ring/.$task.parts" ] && resume=(--resume)  # an interrupted one
    $OCC replay "$OUT/data/$task" --cameras ring --workers "$WORKERS" --verify "${resume[@]}" \
      --out "$OUT/ring/$task"
  fi
  datasets+=(--dataset "$OUT/ring/$task")
done

if [ ! -f "$OUT/ckpt/tokenizer/vq.safetensors" ]; then
  stamp "train the tokenizer"
  "${TRAIN[@]}" --policy univiewvla "${datasets[@]}" --stage tokenizer $(steps "$TOK_STEPS") \
    "${common[@]}" --out "$OUT/ckpt/tokenizer"
fi
for policy in two_camera three_camera univiewvla; do
  ck="$OUT/ckpt/$policy"
  side=(); [ "$policy" = three_camera ] && side=("${TRAIN_SIDE[@]}")  # trained as scored
  if ! grep -q '"action"' "$ck/training.json" 2>/dev/null; then
    stamp "train $policy: world (stage 1)"
    "${TRAIN[@]}" --policy "$policy" "${datasets[@]}" --stage world --init "$OUT/ckpt/tokenizer" \
      $(steps "$WORLD_STEPS") "${side[@]}" "${common[@]}" --out "$ck"
    stamp "train $policy: action (stage 2)"
    "${TRAIN[@]}" --policy "$policy" "${datasets[@]}" --stage action $(steps "$ACTION_STEPS") \
      "${side[@]}" "${common[@]}" --out "$ck"
  fi
done

# row name | policy | policy args
rows=("Two-Camera Policy|two_camera|"
      "Three-Camera Policy|three_camera|${SIDE[*]:-}"
      "UniviewVLA (Manual)|univiewvla|${MANUAL[*]}"
      "UniviewVLA (Entropy)|univiewvla|--policy-arg views=auto")
task_list=$(echo $TASKS | tr ' ' ',')
mkdir -p "$OUT/board"
if [ ! -f "$OUT/board/board.json" ]; then  # the board ranks the tasks run, N episodes each
  $PY -c 'import json, sys; print(json.dumps({"episodes": int(sys.argv[1]), "tasks": sys.argv[2:]}))' \
    "$EPISODES" $TASKS > "$OUT/board/board.json"
fi
for row in "${rows[@]}"; do
  IFS='|' read -r name policy extra <<< "$row"
  run="$OUT/score/$(echo "$name" | tr 'A-Z' 'a-z' | tr -c 'a-z0-9\n' '-' | tr -s '-' | sed 's/-*$//')"
  if [ ! -f "$run/summary.json" ]; then
    stamp "score $name"
    resume=(); [ -f "$run/run.json" ] && resume=(--resume)
    # shellcheck disable=SC2086  # extra holds whole --policy-arg pairs
    $OCC score --policy "$policy" --policy-arg checkpoint="$OUT/ckpt/$policy" $extra \
      --policy-arg device="$DEVICE" --tasks "$task_list" --episodes "$EPISODES" \
      --workers "$WORKERS" "${resume[@]}" --out "$run"
  fi
  $OCC leaderboard add "$run" --root "$OUT/board" --episodes "$EPISODES" --name "$name" --replace
done
$OCC leaderboard build --root "$OUT/board"

# the rows beside the paper's Table 4, each paper number under its own task
$PY "$(dirname "$0")/table4.py" "$OUT" $TASKS
stamp "done: $OUT/table4.md, $OUT/board/README.md"
