"""Where seed 1's Down timeouts leave the ball: base yaw and radius of the final ball position,
from the committed eval records (reporting seeds) and the paint-balls round (selection seeds).

Run from the repository root: python results/2026-12-25-down-stall/final_ball.py
"""

import json
import math
from pathlib import Path

EVALS = "results/reproduce/eval/bi-vla-minilm-two-source"
ROUND = "results/2026-12-25-paint-balls"
FILES = {
    "reporting, seed 0, Two-Source": f"{EVALS}/two-source.json",
    "reporting, seed 0, Three-ball": f"{EVALS}/three-ball.json",
    "reporting, seed 1, Two-Source": f"{EVALS}-seed-1/two-source.json",
    "reporting, seed 1, Three-ball": f"{EVALS}-seed-1/three-ball.json",
    "selection, seed 1, Two-Source": f"{ROUND}/selection-seed-1-two-source.json",
    "selection, seed 1, Three-ball": f"{ROUND}/selection-seed-1-three-ball.json",
}


def report(path: str) -> dict:
    record = json.loads(Path(path).read_text())
    if "results" in record:  # a bivla reproduce stage record
        record = record["results"]
    return record.get("report", record)


for name, path in FILES.items():
    trials = [t for t in report(path)["trials"] if t["condition"] == "down"]
    stuck = [t for t in trials if t["outcome"] == "timeout"]
    yaw = sorted(round(math.atan2(t["final_ball_xy"][1], t["final_ball_xy"][0]), 2) for t in stuck)
    turned = sum(y < -0.79 for y in yaw)
    inside = sum(bool(t["in_target_of"]) for t in stuck)
    print(
        f"{name}: Down {sum(t['outcome'] == 'success' for t in trials)}/{len(trials)} placed, "
        f"{len(stuck)} timeouts; ball yaw < -0.79 rad in {turned}, in a target in {inside}; "
        f"yaw {yaw}"
    )
print(f"Down source: yaw {math.atan2(-0.12, 0.14):.3f} rad, radius {math.hypot(0.14, 0.12):.3f} m")
