#!/bin/bash
# Issue 29, item 3: does painting balls into the training images (`--paint-balls`) make the
# per-task Two-Source Bi-VLA tolerate Three-ball's distractors? The plan:
# docs/experiments/2026-12-25-paint-balls.md. The data: results/2026-12-18-shift-dropout's
# Two-Source collection (`bivla reproduce --only collect/two-source`, operator seeds 0-2 and
# 1000-1002); the comparison: that round's `sd-two-source-seed-S` weights (today's recipe,
# the same command without --paint-balls).
# Usage: run.sh train SEED [P]     (P: the probability, default 0.5; RESUME=1 continues an
#                                  interrupted run from its last checkpoint; TASK=two-target
#                                  trains on DIR/data/two-target, default two-source)
#        run.sh eval CKPT TASK NAME [FIRST_SEED] [TRIALS]
set -e
B=${BIVLA:-bivla}
D=${DIR:-/tmp/f15}
if [ "$1" = train ]; then
  seed=$2
  p=${3:-0.5}
  task=${TASK:-two-source}
  R=$D/pt-$task-seed-$seed
  echo "train paint $p $task seed $seed $(date +%T)"
  $B train --dataset $D/data/$task --variant bi-vla --encoder minilm --paint-balls "$p" \
    --seed "$seed" --threads 1 --no-progress --out $R ${RESUME:+--resume} >> $R.train.log 2>&1
  echo "trained paint $p $task seed $seed $(date +%T)"
else
  ckpt=$2
  task=$3
  name=$4
  first=${5:-500}
  trials=${6:-50}
  echo "eval $name on $task, seeds $first.. x $trials $(date +%T)"
  $B eval --policy "$ckpt" --task "$task" --trials "$trials" --seed "$first" --workers 2 \
    --videos 0 --out "$D/ev-$name-$task" --json "$D/ev-$name-$task.json" > "$D/ev-$name-$task.log" 2>&1
  echo "evaluated $name on $task $(date +%T)"
fi
