#!/bin/bash
# The benchmarks behind docs/experiments/2026-12-18-fused-adamw.md, one after the other on an
# idle VM. 1: training samples/s of the old default (frozen 0, float32) and today's (frozen 15,
# bf16 here), side by side, with the profile of today's step; both variants use the optimizer
# of the code under test. 2: the profile with the per-tensor AdamW of the commit before
# (OLD: a checkout of it). 3: the wall time of the default recipe as bivla train runs it
# (3000 steps, 2 threads) on the 12 demonstrations.   Usage: OLD=DIR bench.sh
set -e
cd /work/main
B=.venv/bin/bivla
R=results/2026-12-18-fused-adamw
D=/tmp/f15/data
$B bench policy --checkpoint checkpoints/bi-vla-default --train-steps 5 --compare-frozen 0:f32,15 \
  --profile --json > $R/bench-policy.json
(cd "$OLD" && PYTHONPATH=$OLD /work/main/.venv/bin/bivla bench policy --checkpoint \
  checkpoints/bi-vla-default --train-steps 5 --iterations 5 --profile --json) > $R/bench-policy-old.json
mkdir -p /tmp/fused-wall
/usr/bin/time -v $B train --dataset $D/two-target --dataset $D/two-source --threads 2 --no-progress \
  --out /tmp/fused-wall/run > /tmp/fused-wall/train.log 2> /tmp/fused-wall/time.log
cp /tmp/fused-wall/run/train_log.jsonl /tmp/fused-wall/run/config.json /tmp/fused-wall/time.log $R/
