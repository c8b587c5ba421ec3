#!/bin/bash
# bivla train's defaults (3000 steps, frozen 15, bf16 autocast on this CPU) on the 12
# demonstrations of results/2026-12-18-frozen15-bf16, 2 threads, nothing else running.
cd /work/main
/usr/bin/time -v .venv/bin/bivla train --dataset /tmp/f15/data/two-target \
  --dataset /tmp/f15/data/two-source --threads 2 --no-progress --out /tmp/f15/wall/default \
  > /tmp/f15/wall/train.log 2> /tmp/f15/wall/time.log
