#!/bin/bash
# Issue 29, item 3: which ball breaks the Two-Source Bi-VLA's Down trials on Three-ball.
# 20 Down (or Up) trials per scene, selection seeds 500-519, lockstep, in one process
# (ablate.py: `bivla eval`'s own code on scenes that differ from Three-ball by one ball).
# The weights: results/2026-12-18-shift-dropout/run.sh (candidate = today's recipe, `sd-`;
# baseline = the recipe before image shifts and state dropout, `pb-`), code at commit b7f7e4d.
# Usage: run.sh CKPT_DIR (holding sd-two-source-seed-{0,1} and pb-two-source-seed-0), from the
# repository root with its .venv active
set -e
W=${1:-/tmp/f15}
D=$(dirname "$0")
run() { # name checkpoint scene condition
  echo "$1 $3 $4 $(date +%T)"
  python "$D/ablate.py" "$2" "$3" "$4" 20 500 "$D/$1-${3//[:,]/_}-$4.json" | tail -1
}
for s in 0 1; do
  for scene in three-ball no-beyond no-other-source; do
    run s$s "$W/sd-two-source-seed-$s" $scene down
  done
done
run s0 "$W/sd-two-source-seed-0" no-other-source up
run s0 "$W/sd-two-source-seed-0" no-beyond up
for scene in no-other-source no-beyond three-ball; do
  run pb0 "$W/pb-two-source-seed-0" $scene down
done
for xy in 0.36,0.0 0.30,0.12 0.30,-0.12 0.05,0.15; do
  run s0 "$W/sd-two-source-seed-0" "beyond-at:$xy" down
done
