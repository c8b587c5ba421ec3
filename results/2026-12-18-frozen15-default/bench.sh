#!/bin/bash
# The benchmarks behind docs/experiments/2026-12-18-frozen15-default.md, one after the other on
# an idle VM: training samples/s of today's default against the old one, side by side, with the
# step profile of each (the new one on the recorded data too), and evaluation throughput.
set -e
cd /work/main
B=.venv/bin/bivla
R=results/2026-12-18-frozen15-default
$B bench policy --checkpoint checkpoints/bi-vla-default --train-steps 5 --compare-frozen 0:f32,15 \
  --profile --dataset /tmp/f15/data/two-target --json > $R/bench-policy.json
$B bench policy --checkpoint checkpoints/bi-vla-default --train-steps 5 --iterations 5 \
  --frozen-blocks 0 --precision f32 --profile --json > $R/bench-policy-old-default.json
$B bench eval --trials 20 --json > $R/bench-eval.json
