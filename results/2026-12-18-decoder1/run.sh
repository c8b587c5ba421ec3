#!/bin/bash
# One decoder layer (--decoder-layers 1; the original ACT code built 7 and used only the first)
# on top of today's default (frozen 15, bf16 autocast), the base recipe, training seeds 0 and 1
# (run side by side, one thread each), on the same 12 demonstrations as
# results/2026-12-18-frozen15-bf16 (seeds 0-2 per condition), whose 7-layer runs are the other
# arm. Evaluated on the decision seeds 500-549, 50 per condition.   Usage: run.sh SEED
# CODE: a checkout of the commit under test (the runs used db27692, "bivla train --decoder-layers N").
set -e
CODE=${CODE:-/work/main}
cd "$CODE"
export PYTHONPATH=$CODE
B=/work/main/.venv/bin/bivla
D=/tmp/f15
seed=$1
R=$D/dec1-seed-$seed
echo "train seed $seed $(date +%T)"
$B train --dataset $D/data/two-target --dataset $D/data/two-source --variant bi-vla --encoder minilm \
  --steps 5200 --lr-decay-steps 1200 --frozen-blocks 15 --precision bf16 --decoder-layers 1 \
  --seed $seed --threads 1 --no-progress --out $R > $R.train.log 2>&1
echo "eval seed $seed $(date +%T)"
for task in two-target two-source; do
  $B eval --policy $R --task $task --trials 50 --seed 500 --workers 1 --videos 0 \
    --out $R-eval-$task --json $R-eval-$task.json > $R-eval-$task.log 2>&1
done
echo "done seed $seed $(date +%T)"
