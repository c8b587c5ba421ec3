#!/bin/bash
# reporting seeds 10000-10049: the candidate's figures on seeds used for no choice
set -e
cd /tmp/sd-code
export PYTHONPATH=/tmp/sd-code
B=/work/main/.venv/bin/bivla
ckpt=$1; task=$2; name=$3
echo "report-eval $name on $task $(date +%T)"
$B eval --policy $ckpt --task $task --trials 50 --seed 10000 --workers 2 --videos 0 \
  --out /tmp/f15/rep-$name-$task --json /tmp/f15/rep-$name-$task.json > /tmp/f15/rep-$name-$task.log 2>&1
echo "report-evaluated $name on $task $(date +%T)"
