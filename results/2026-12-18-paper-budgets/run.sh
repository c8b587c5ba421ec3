#!/bin/bash
# Issue 29, item 2: per-task Bi-VLA (MiniLM) on the paper's budget (3 Up + 3 Down demonstrations
# of one task, operator seeds 0-2 / 1000-1002: bivla reproduce's collection), trained with
# today's defaults of `bivla train` (8000 steps, frozen 15, bf16, 7 decoder layers, fused
# AdamW), one thread, two runs side by side. Evaluated on reporting seeds 10000-10049 (bivla
# reproduce's EVAL_SEED, used for no choice), 50 per condition: a Two-Target model on
# Two-Target, a Two-Source model on Two-Source and Three-ball.
# Usage: CODE=DIR run.sh TASK SEED   (DIR: a checkout of the commit under test)
set -e
CODE=${CODE:-/work/main}
cd "$CODE"
export PYTHONPATH=$CODE
B=/work/main/.venv/bin/bivla
D=/tmp/f15
task=$1
seed=$2
R=$D/pb-$task-seed-$seed
echo "train $task seed $seed $(date +%T)"
$B train --dataset $D/data/$task --variant bi-vla --encoder minilm \
  --seed $seed --threads 1 --no-progress --out $R > $R.train.log 2>&1
echo "eval $task seed $seed $(date +%T)"
evals=$task
[ "$task" = two-source ] && evals="two-source three-ball"
for e in $evals; do
  $B eval --policy $R --task $e --trials 50 --seed 10000 --workers 1 --videos 0 \
    --out $R-eval-$e --json $R-eval-$e.json > $R-eval-$e.log 2>&1
done
echo "done $task seed $seed $(date +%T)"
