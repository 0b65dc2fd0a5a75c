#!/usr/bin/env bash
# A first learned policy on occbench (issue 16, item 6): LeRobot ACT on scene2_bowl,
# trained on one CPU core under a wall-clock cap, scored by `occbench score --policy lerobot`
# over the protocol's 50 init states, on an experiment board.
#
#   bench/first_success.sh [OUT_DIR] [DEMOS] [TRAIN_MINUTES]
#
# Demonstrations: the scripted expert from freshly sampled layouts, seeds 100000 on
# (--init sampled); the scored episodes start from the task's stored init states, whose
# seeds are 0..49, so no scored layout is a training layout. Frames are re-rendered from the
# stored simulator states at SIZE pixels (exact renders, as the scorer gives them), the last
# HOLDOUT episodes are kept out of training (open-loop error), closed-loop checks use
# sampled seeds 500000 on. Env: SIZE (64), BATCH (16), CHUNK (20), ENSEMBLE (0.01: temporal
# ensembling at score time; 0: chunks of ACTION_STEPS), EPISODES (50), THREADS (1).
set -euo pipefail
OUT=${1:-out/first_success}
DEMOS=${2:-100}
MINUTES=${3:-62}
SIZE=${SIZE:-64}
BATCH=${BATCH:-16}
CHUNK=${CHUNK:-20}
HOLDOUT=${HOLDOUT:-10}
BOARD=${BOARD:-$OUT/board}   # the experiment board (leaderboard/experiments/NAME to publish)
ENSEMBLE=${ENSEMBLE:-0.01}
ACTION_STEPS=${ACTION_STEPS:-10}
EPISODES=${EPISODES:-50}
THREADS=${THREADS:-1}
LR=${LR:-2e-4}
INIT=${INIT:-}   # a checkpoint to fine-tune from (run 2 of act-scene2-cpu: LR=1e-4, warm-up 20)
WORKERS=${WORKERS:-1}   # score's episodes at once
NAME=${NAME:-ACT (LeRobot, ${SIZE}px, one CPU core)}   # the board row
CKPT=${CKPT:-last}   # the checkpoint scored (a step_NNNNNN folder of OUT/ckpt, or last)
TASK=scene2_bowl
OCC=${OCC:-.venv/bin/occbench}
PY=${PY:-.venv/bin/python}
FS="$PY bench/first_success.py"
export PYTHONWARNINGS=ignore OMP_NUM_THREADS=$THREADS MKL_NUM_THREADS=$THREADS HF_HUB_OFFLINE=1
mkdir -p "$OUT"
stamp() { echo "[$(date +%H:%M:%S)] $*"; }

if [ ! -f "$OUT/data/$TASK/meta/info.json" ]; then
  stamp "collect $DEMOS demonstrations"
  $OCC collect --task "$TASK" --device scripted --episodes "$DEMOS" --init sampled \
    --seed 100000 --view none --image-size 96 --out "$OUT/data/$TASK"
fi
if [ ! -f "$OUT/frames$SIZE.npz" ]; then
  stamp "re-render frames at $SIZE px"
  $FS frames "$OUT/data/$TASK" "$OUT/frames$SIZE.npz" --size "$SIZE"
fi
if [ ! -f "$OUT/ckpt/losses.json" ] || ! grep -q '"seconds"' "$OUT/ckpt/losses.json"; then
  stamp "train ACT for $MINUTES min"
  init=(); [ -n "$INIT" ] && init=(--init "$INIT" --warmup 20)
  $FS train "$OUT/frames$SIZE.npz" "$OUT/ckpt" --minutes "$MINUTES" --batch "$BATCH" \
    --chunk "$CHUNK" --holdout "$HOLDOUT" --threads "$THREADS" --lr "$LR" "${init[@]}"
fi
stamp "open-loop error on the $HOLDOUT held-out demonstrations"
$FS heldout "$OUT/frames$SIZE.npz" "$OUT/ckpt/$CKPT" --holdout "$HOLDOUT" --out "$OUT/heldout.json"

# the scored checkpoint, its inference set to ENSEMBLE / ACTION_STEPS
policy="$OUT/policy"
rm -rf "$policy" && cp -r "$OUT/ckpt/$CKPT" "$policy"
$PY - "$policy/config.json" "$ENSEMBLE" "$ACTION_STEPS" <<'EOF'
import json, sys
path, coeff, steps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
config = json.load(open(path))
config["temporal_ensemble_coeff"] = coeff or None
config["n_action_steps"] = 1 if coeff else steps
json.dump(config, open(path, "w"), indent=4)
EOF
run="$OUT/score/act"
if [ ! -f "$run/summary.json" ]; then
  stamp "score $EPISODES episodes"
  resume=(); [ -f "$run/run.json" ] && resume=(--resume)
  $OCC score --policy lerobot --policy-arg path="$policy" --tasks "$TASK" \
    --episodes "$EPISODES" --workers "$WORKERS" --video "${resume[@]}" --out "$run"
fi
mkdir -p "$BOARD"
if [ ! -f "$BOARD/board.json" ]; then
  echo "{\"episodes\": $EPISODES, \"tasks\": [\"$TASK\"]}" > "$BOARD/board.json"
fi
$OCC leaderboard add "$run" --root "$BOARD" --episodes "$EPISODES" --replace \
  --name "$NAME"
$OCC leaderboard build --root "$BOARD"
$FS plot "$OUT/ckpt" "$BOARD/loss_act.png"
cp "$OUT/heldout.json" "$BOARD/heldout.json"
# the run's own notes (run.md, by hand) after the board's table: build rewrites README.md
[ -f "$BOARD/run.md" ] && { echo; cat "$BOARD/run.md"; } >> "$BOARD/README.md"
stamp "done: $BOARD/README.md"
