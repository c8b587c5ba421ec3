"""The table of the saliency page from OUT (run.sh's folder, or this folder: its copies
OUT/<model>/<condition>-<seed>.json of each run's saliency.json): per model, scene condition and
instruction, the overhead camera's effect at each ball (mean over the scenes) and how many
scenes put more effect on distractor1 (the other source's ball) than on the ball to move.
Usage: python summary.py OUT"""

import json
import statistics
import sys
from pathlib import Path

out = Path(sys.argv[1])
print("| model | scene | instruction | ball | distractor1 | distractor2 | peak | distractor1 > ball |")
print("|---|---|---|---|---|---|---|---|")
for model in sorted(p.name for p in out.iterdir() if p.is_dir()):
    for condition in ("up", "down"):
        found = sorted((out / model).glob(f"{condition}-*"))
        runs = [json.loads((p / "saliency.json" if p.is_dir() else p).read_text()) for p in found]
        for text in dict.fromkeys(m["instruction"] for r in runs for m in r["maps"]):
            maps = [m for r in runs for m in r["maps"]
                    if m["instruction"] == text and m["camera"] == "overhead"]
            mean = {b: statistics.mean(m["balls"][b] for m in maps)
                    for b in ("ball", "distractor1", "distractor2")}
            peak = statistics.mean(m["peak"]["effect"] for m in maps)
            more = sum(m["balls"]["distractor1"] > m["balls"]["ball"] for m in maps)
            print(f"| {model} | {condition} | {text!r} | {mean['ball']:.3f} | "
                  f"{mean['distractor1']:.3f} | {mean['distractor2']:.3f} | {peak:.3f} | "
                  f"{more} of {len(maps)} |")

# How much the instruction changes the maps: per model and camera, over the scenes, the
# correlation of the maps under the two instructions and their mean |difference| / mean.
import numpy as np  # noqa: E402

print("\n| model | camera | correlation, mean (min) | mean abs difference / mean effect |")
print("|---|---|---|---|")
for model in sorted(p.name for p in out.iterdir() if p.is_dir()):
    for camera in ("overhead", "gripper"):
        corr, diff = [], []
        for path in sorted((out / model).iterdir()):
            report = json.loads((path / "saliency.json" if path.is_dir() else path).read_text())
            a, b = (np.array(m["effect"]) for m in report["maps"] if m["camera"] == camera)
            corr.append(np.corrcoef(a.ravel(), b.ravel())[0, 1])
            diff.append(np.abs(a - b).mean() / ((a.mean() + b.mean()) / 2))
        print(f"| {model} | {camera} | {np.mean(corr):.3f} ({min(corr):.3f}) | {np.mean(diff):.3f} |")
