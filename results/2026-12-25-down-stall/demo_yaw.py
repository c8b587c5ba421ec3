"""The base yaw of the Two-Source demonstrations that `bivla reproduce` collected (3 Up + 3 Down,
runs/reproduce/datasets/two-source): its extreme over each episode, rad.

Run from the repository root after `bivla reproduce` has collected them:
    .venv/bin/python results/2026-12-25-down-stall/demo_yaw.py
"""

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

for path in sorted(Path("runs/reproduce/datasets/two-source/data/chunk-000").glob("*.parquet")):
    table = pq.read_table(path)
    yaw = np.array(table.column("observation.state").to_pylist())[:, 0]
    task = table.column("task_index")[0].as_py()
    print(f"{path.name}: task_index {task}, {len(yaw)} frames, "
          f"yaw min {yaw.min():+.3f} max {yaw.max():+.3f}")  # fmt: skip
