#!/bin/bash
# Issue 29, a recipe decision: per-task Bi-VLA (MiniLM) on the paper's budget (3 Up + 3 Down,
# operator seeds 0-2 / 1000-1002, the data of results/2026-12-18-paper-budgets), today's
# defaults plus `--image-shift 4 --state-dropout 0.25` (the augmentations of the shipped
# fine-tunes), one thread, two runs side by side. Evaluated on the selection seeds 500-549, 50
# per condition, beside the baseline's weights (the paper-budget runs) on the same seeds.
# Usage: CODE=DIR run.sh train TASK SEED    (DIR: a checkout of the commit under test)
#        CODE=DIR run.sh base TASK SEED     (the baseline: the same without the two flags, for
#                                           when the paper-budget runs' weights are gone)
#        CODE=DIR run.sh eval CKPT TASK NAME
set -e
CODE=${CODE:-/work/main}
cd "$CODE"
export PYTHONPATH=$CODE
B=/work/main/.venv/bin/bivla
D=/tmp/f15
if [ "$1" = train ]; then
  task=$2
  seed=$3
  R=$D/sd-$task-seed-$seed
  echo "train $task seed $seed $(date +%T)"
  $B train --dataset $D/data/$task --variant bi-vla --encoder minilm \
    --image-shift 4 --state-dropout 0.25 \
    --seed $seed --threads 1 --no-progress --out $R > $R.train.log 2>&1
  echo "trained $task seed $seed $(date +%T)"
elif [ "$1" = base ]; then
  task=$2
  seed=$3
  R=$D/pb-$task-seed-$seed
  echo "train baseline $task seed $seed $(date +%T)"
  $B train --dataset $D/data/$task --variant bi-vla --encoder minilm \
    --seed $seed --threads 1 --no-progress --out $R > $R.train.log 2>&1
  echo "trained baseline $task seed $seed $(date +%T)"
else
  ckpt=$2
  task=$3
  name=$4
  echo "eval $name on $task $(date +%T)"
  $B eval --policy $ckpt --task $task --trials 50 --seed 500 --workers 2 --videos 0 \
    --out $D/sel-$name-$task --json $D/sel-$name-$task.json > $D/sel-$name-$task.log 2>&1
  echo "evaluated $name on $task $(date +%T)"
fi
