#!/bin/bash
# Training seed 0 of the same per-task Bi-VLA (MiniLM) configurations, as stages of the full
# experiment (issue 30): `bivla reproduce` collects the same 3 Up + 3 Down demonstrations
# (operator seeds 0-2 / 1000-1002), trains with the same defaults (seed 0, one thread) and
# evaluates on the same seeds (10000-10049, 50 per condition; Two-Target also with the
# instruction swap, Two-Source also on Three-ball). Its stage records go to
# $CODE/results/reproduce (to be committed).   Usage: CODE=DIR reproduce.sh TASK
set -e
CODE=${CODE:-/work/main}
cd "$CODE"
export PYTHONPATH=$CODE
B=/work/main/.venv/bin/bivla
task=$1
O=/tmp/f15/rep-$task
echo "reproduce $task $(date +%T)"
$B reproduce --only "eval/bi-vla-minilm-$task/*" --out $O --results $O/results.md \
  --workers 1 > $O.log 2>&1
echo "done $task $(date +%T)"
