#!/bin/bash
# Issue 29, item 3 (why Three-ball fails): occlusion maps (bivla saliency) of the first chunk
# of Three-ball scenes 500-504, both conditions, under both instructions, for the shipped
# checkpoint and the two per-task Two-Source models of the paper-budget page (seeds 0, 1).
# Usage: CODE=DIR run.sh OUT [AT]   (DIR: a checkout of the commit under test; AT: sim s into
# the episode, bivla saliency --at, default 0: the first chunk)
set -e
CODE=${CODE:-/work/main}
cd "$CODE"
export PYTHONPATH=$CODE
B=/work/main/.venv/bin/bivla
OUT=$1
AT=${2:-0}
declare -A MODELS=(
  [shipped]=$CODE/checkpoints/bi-vla-default
  [two-source-seed-0]=/tmp/f15/rep-two-source/checkpoints/bi-vla-minilm-two-source
  [two-source-seed-1]=/tmp/f15/pb-two-source-seed-1
)
for name in shipped two-source-seed-0 two-source-seed-1; do
  for condition in up down; do
    for seed in 500 501 502 503 504; do
      $B saliency --policy ${MODELS[$name]} --task three-ball --condition $condition \
        --seed $seed --at $AT --out $OUT/$name/$condition-$seed > /dev/null
    done
  done
  echo "$name done $(date +%T)"
done
