#!/bin/bash
# Today's default model and optimizer (frozen 15, bf16 autocast, 7 decoder layers, fused AdamW)
# for 8000 steps (decayed over the last 2000: bivla train's default quarter) instead of the base
# recipe's 5200 (decayed over 1200), training seeds 0 and 1 (run side by side, one thread each),
# on the same 12 demonstrations as results/2026-12-18-frozen15-bf16 (seeds 0-2 per condition),
# whose 5200-step runs are the other arm. Evaluated on the decision seeds 500-549, 50 per
# condition.   Usage: CODE=DIR run.sh SEED   (DIR: a checkout of the commit under test)
set -e
CODE=${CODE:-/work/main}
cd "$CODE"
export PYTHONPATH=$CODE
B=/work/main/.venv/bin/bivla
D=/tmp/f15
seed=$1
R=$D/s8000-seed-$seed
echo "train seed $seed $(date +%T)"
$B train --dataset $D/data/two-target --dataset $D/data/two-source --variant bi-vla --encoder minilm \
  --steps 8000 --seed $seed --threads 1 --no-progress --out $R > $R.train.log 2>&1
echo "eval seed $seed $(date +%T)"
for task in two-target two-source; do
  $B eval --policy $R --task $task --trials 50 --seed 500 --workers 1 --videos 0 \
    --out $R-eval-$task --json $R-eval-$task.json > $R-eval-$task.log 2>&1
done
echo "done seed $seed $(date +%T)"
