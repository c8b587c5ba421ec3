#!/bin/bash
set -e
cd /work/main
B=.venv/bin/bivla
D=/tmp/f15
echo "collect $(date +%T)"
$B router > $D/router.log 2>&1 &
RP=$!
sleep 2
$B robot --clock lockstep > $D/robot.log 2>&1 &
BP=$!
sleep 8
$B collect --task two-target --per-condition 3 --out $D/data/two-target --no-progress > $D/collect-tt.log 2>&1
$B collect --task two-source --per-condition 3 --out $D/data/two-source --no-progress > $D/collect-ts.log 2>&1
kill -INT $BP; sleep 2; kill -INT $RP; wait $BP $RP || true
echo "train $(date +%T)"
$B train --dataset $D/data/two-target --dataset $D/data/two-source --variant bi-vla --encoder minilm \
  --steps 5200 --lr-decay-steps 1200 --frozen-blocks 15 --seed 0 --threads 2 --no-progress \
  --out $D/run > $D/train.log 2>&1
echo "eval $(date +%T)"
for task in two-target two-source; do
  $B eval --policy $D/run --task $task --trials 50 --seed 500 --workers 2 --videos 0 \
    --out $D/eval-$task --json $D/eval-$task.json > $D/eval-$task.log 2>&1
done
echo "done $(date +%T)"
