#!/bin/bash
# Today's default recipe (frozen 0, float32 on the CPU), the base recipe, training seeds 0 and 1
# (run side by side, one thread each), on the same 12 demonstrations as
# results/2026-12-18-frozen15-bf16 (seeds 0-2 per condition). Evaluated on the decision seeds
# 500-549, 50 per condition.   Usage: run.sh SEED
set -e
cd /work/main
B=.venv/bin/bivla
D=/tmp/f15
seed=$1
R=$D/f0-seed-$seed
echo "train seed $seed $(date +%T)"
$B train --dataset $D/data/two-target --dataset $D/data/two-source --variant bi-vla --encoder minilm \
  --steps 5200 --lr-decay-steps 1200 --frozen-blocks 0 --seed $seed --threads 1 \
  --no-progress --out $R > $R.train.log 2>&1
echo "eval seed $seed $(date +%T)"
for task in two-target two-source; do
  $B eval --policy $R --task $task --trials 50 --seed 500 --workers 1 --videos 0 \
    --out $R-eval-$task --json $R-eval-$task.json > $R-eval-$task.log 2>&1
done
echo "done seed $seed $(date +%T)"
