#!/bin/bash
# training_cpu (the default recipe's samples/s, 20 timed steps, 1 thread) of the commit before
# the fused AdamW (OLD: a checkout of it) and of this one, alternated three times on an idle
# VM; prints each run's samples/s and both medians.   Usage: OLD=DIR bench-side-by-side.sh
set -e
cd /work/main
R=results/2026-12-18-fused-adamw
run() {  # $1: code folder
  (cd "$1" && PYTHONPATH=$1 /work/main/.venv/bin/bivla bench policy --checkpoint \
    checkpoints/bi-vla-default --train-steps 20 --iterations 3 --json) |
    python3 -c "import json,sys; print(json.load(sys.stdin)['training_cpu']['samples_per_s'])"
}
for i in 1 2 3; do
  echo "old $(run "$OLD")"
  echo "new $(run /work/main)"
done | tee $R/side-by-side.txt
python3 - $R/side-by-side.txt <<'PY' | tee -a $R/side-by-side.txt
import statistics, sys
rows = [line.split() for line in open(sys.argv[1]) if line[:3] in ("old", "new")]
old = statistics.median(float(v) for k, v in rows if k == "old")
new = statistics.median(float(v) for k, v in rows if k == "new")
print(f"median old {old:.2f} new {new:.2f} samples/s, ratio {new / old:.3f}")
PY
