"""The tables of the saliency page from OUT (run.sh's folder, or a folder of copies
OUT/<model>/<condition>-<seed>.json of each run's saliency.json): per model, scene condition
and instruction, per camera, the effect at each ball (mean over the scenes where it is in
view, and in how many), and how many scenes put more effect on distractor1 (the other
source's ball) than on the ball to move; then how much the instruction changes the maps.
Usage: python summary.py OUT"""

import json
import statistics
import sys
from pathlib import Path

import numpy as np

BALLS = ("ball", "distractor1", "distractor2")
out = Path(sys.argv[1])
models = sorted(p.name for p in out.iterdir() if p.is_dir())


def runs(model: str, condition: str = "") -> list[dict]:
    found = sorted((out / model).glob(f"{condition}*"))
    return [json.loads((p / "saliency.json" if p.is_dir() else p).read_text()) for p in found]


def cell(values: list) -> str:
    seen = [v for v in values if v is not None]
    if not seen:
        return "not in view"
    where = "" if len(seen) == len(values) else f" ({len(seen)} in view)"
    return f"{statistics.mean(seen):.3f}{where}"


for camera in ("overhead", "gripper"):
    print(f"\n{camera} camera, at {runs(models[0])[0].get('at_s', 0.0)} s:\n")
    print(
        "| model | scene | instruction | ball | distractor1 | distractor2 | peak "
        "| distractor1 > ball |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for model in models:
        for condition in ("up", "down"):
            reports = runs(model, condition)
            for text in dict.fromkeys(m["instruction"] for r in reports for m in r["maps"]):
                maps = [
                    m
                    for r in reports
                    for m in r["maps"]
                    if m["instruction"] == text and m["camera"] == camera
                ]
                at = {b: cell([m["balls"][b] for m in maps]) for b in BALLS}
                peak = statistics.mean(m["peak"]["effect"] for m in maps)
                more = sum(
                    (m["balls"]["distractor1"] or 0) > (m["balls"]["ball"] or 0) for m in maps
                )
                print(
                    f"| {model} | {condition} | {text!r} | {at['ball']} | "
                    f"{at['distractor1']} | {at['distractor2']} | {peak:.3f} | "
                    f"{more} of {len(maps)} |"
                )

print("\n| model | camera | correlation, mean (min) | mean abs difference / mean effect |")
print("|---|---|---|---|")
for model in models:
    for camera in ("overhead", "gripper"):
        corr, diff = [], []
        for report in runs(model):
            a, b = (np.array(m["effect"]) for m in report["maps"] if m["camera"] == camera)
            corr.append(np.corrcoef(a.ravel(), b.ravel())[0, 1])
            diff.append(np.abs(a - b).mean() / ((a.mean() + b.mean()) / 2))
        print(
            f"| {model} | {camera} | {np.mean(corr):.3f} ({min(corr):.3f}) | {np.mean(diff):.3f} |"
        )
