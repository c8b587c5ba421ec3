"""``bivla dataset info|validate|plot``: inspect the datasets the recorder and collector write."""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path
from typing import Any

from services.recorder.dataset import layout


def summary(root: Path) -> dict[str, Any]:
    """What ``bivla dataset info`` prints, as data."""
    from services.recorder.dataset.reader import Dataset

    ds = Dataset(root)
    features = ds.info.get("features", {})
    return {
        "root": str(root),
        "codebase_version": ds.info.get("codebase_version"),
        "fps": ds.fps,
        "episodes": len(ds.episodes),
        "frames": int(ds.info.get("total_frames", 0)),
        "tasks": ds.tasks(),
        "outcomes": dict(Counter(str(e.get("outcome", "")) for e in ds.episodes)),
        "conditions": dict(Counter(str(e.get("condition", "")) for e in ds.episodes)),
        "videos": {k: features.get(k, {}).get("shape") for k in layout.IMAGE_KEYS},
        "episode_rows": [
            {
                k: e.get(k)
                for k in (
                    "episode_index",
                    "episode_id",
                    "task_name",
                    "condition",
                    "seed",
                    "outcome",
                    "length",
                    "joints_1khz/length",
                )
            }
            for e in ds.episodes
        ],
    }


def _info(args: argparse.Namespace) -> int:
    data = summary(Path(args.dir))
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    print(
        f"{data['root']}: LeRobotDataset {data['codebase_version']}, {data['fps']} fps, "
        f"{data['episodes']} episodes, {data['frames']} frames "
        f"({data['frames'] / max(data['fps'], 1):.1f} s)"
    )
    print(f"tasks: {', '.join(repr(t) for t in data['tasks'])}")
    print(f"outcomes: {data['outcomes']}  conditions: {data['conditions']}")
    for key, shape in data["videos"].items():
        print(f"{key}: {shape}")
    print(
        f"{'#':>3} {'episode':<20} {'task':<12} {'cond':<6} {'seed':>5} {'outcome':<8} "
        f"{'rows':>6} {'1kHz':>7}"
    )
    for e in data["episode_rows"]:
        print(
            f"{e['episode_index']:>3} {e['episode_id']!s:<20} {e['task_name']!s:<12} "
            f"{e['condition']!s:<6} {e['seed']!s:>5} {e['outcome']!s:<8} {e['length']:>6} "
            f"{e['joints_1khz/length']!s:>7}"
        )
    return 0


def _validate(args: argparse.Namespace) -> int:
    from services.recorder.dataset.validate import validate

    report = validate(Path(args.dir))
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    elif report.ok:
        print(
            f"{report.root}: valid LeRobotDataset v3.0 ({report.episodes} episodes, "
            f"{report.frames} frames)"
        )
    else:
        print(f"{report.root}: {len(report.problems)} problem(s):")
        for problem in report.problems:
            print(f"  - {problem}")
    return 0 if report.ok else 1


def _plot(args: argparse.Namespace) -> int:
    from services.recorder.dataset.plot import plot_dataset

    print(f"wrote {plot_dataset(Path(args.dir), Path(args.out))}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("dataset", help="inspect, validate and plot datasets")
    commands = parser.add_subparsers(dest="dataset_command", required=True, metavar="ACTION")
    info = commands.add_parser("info", help="episodes, tasks, outcomes, video sizes")
    info.add_argument("dir")
    info.add_argument("--json", action="store_true")
    info.set_defaults(func=_info)
    check = commands.add_parser("validate", help="check the v3.0 layout and schema (exit 1: bad)")
    check.add_argument("dir")
    check.add_argument("--json", action="store_true")
    check.set_defaults(func=_validate)
    plot = commands.add_parser("plot", help="joint angles per episode (red Up, blue Down)")
    plot.add_argument("dir")
    plot.add_argument("--out", required=True, help="PNG to write")
    plot.set_defaults(func=_plot)
