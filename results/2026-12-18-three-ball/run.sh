#!/bin/bash
# Issue 29, item 3: why the shipped checkpoint fails Three-ball. One evaluation with the first
# ball each trial lifted (first_lifted, commit 74eb0b4 on), 20 per condition on the reporting
# seeds 10000-10019, and one probe per condition (seed 10000): does the instruction change
# where the chunk goes?   Usage: run.sh   (from the repository root)
set -e
B=${B:-bivla}
$B eval --policy checkpoints/bi-vla-default --task three-ball --trials 20 --seed 10000 --workers 1 \
  --videos 0 --out /tmp/shipped-3b --json results/2026-12-18-three-ball/shipped-eval-three-ball.json
for c in up down; do
  $B probe --policy checkpoints/bi-vla-default --task three-ball --condition $c --seed 10000 \
    --every 10 --json results/2026-12-18-three-ball/shipped-probe-$c-10000.json
done
