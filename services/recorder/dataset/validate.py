"""Check a folder against the LeRobotDataset v3.0 layout and schema this project writes.

Every check adds a plain-language problem to the report instead of raising, so one run lists
everything that is wrong.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bivla.joints import STATE_DIM, STATE_NAMES
from services.recorder.dataset import layout
from services.recorder.dataset.reader import Dataset, vectors
from services.recorder.dataset.stats import STAT_NAMES
from services.recorder.dataset.video import probe_video
from services.recorder.errors import DatasetError

EPISODE_COLUMNS = (
    "episode_index",
    "tasks",
    "length",
    "data/chunk_index",
    "data/file_index",
    "dataset_from_index",
    "dataset_to_index",
)


@dataclass
class Report:
    """Result of :func:`validate`: ``ok`` when ``problems`` is empty."""

    root: str
    problems: list[str] = field(default_factory=list)
    episodes: int = 0
    frames: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems

    def as_dict(self) -> dict[str, Any]:
        return {
            "root": self.root,
            "ok": self.ok,
            "episodes": self.episodes,
            "frames": self.frames,
            "problems": self.problems,
        }


def check_info(ds: Dataset, report: Report) -> None:
    info = ds.info
    if info.get("codebase_version") != layout.CODEBASE_VERSION:
        report.problems.append(f"codebase_version is {info.get('codebase_version')!r}, not v3.0")
    for key in ("fps", "features", "data_path", "video_path", "total_episodes", "total_frames"):
        if key not in info:
            report.problems.append(f"info.json has no {key!r}")
    features = info.get("features", {})
    for key in (layout.STATE_KEY, layout.ACTION_KEY):
        spec = features.get(key, {})
        if spec.get("shape") != [STATE_DIM] or spec.get("names") != list(STATE_NAMES):
            report.problems.append(f"feature {key} must be float32 [15] named by STATE_NAMES")
    for key in layout.IMAGE_KEYS:
        if features.get(key, {}).get("dtype") != "video":
            report.problems.append(f"feature {key} is missing or not a video")
    for key in layout.INDEX_FEATURES:
        if key not in features:
            report.problems.append(f"feature {key} is missing")


def check_episodes(ds: Dataset, report: Report) -> None:
    episodes = ds.episodes
    report.episodes = len(episodes)
    report.frames = sum(int(e.get("length", 0)) for e in episodes)
    missing = [c for c in EPISODE_COLUMNS if episodes and c not in episodes[0]]
    if missing:
        report.problems.append(f"meta/episodes lacks columns {missing}")
        return
    if [e["episode_index"] for e in episodes] != list(range(len(episodes))):
        report.problems.append("episode_index is not 0..n-1 in order")
    if ds.info.get("total_episodes") != len(episodes):
        report.problems.append(
            f"info.json total_episodes={ds.info.get('total_episodes')} but meta/episodes has "
            f"{len(episodes)}"
        )
    if ds.info.get("total_frames") != report.frames:
        report.problems.append(
            f"info.json total_frames={ds.info.get('total_frames')} but episodes sum to "
            f"{report.frames}"
        )
    start = 0
    for e in episodes:
        if (e["dataset_from_index"], e["dataset_to_index"]) != (start, start + e["length"]):
            report.problems.append(f"episode {e['episode_index']}: dataset_from/to_index wrong")
        start += e["length"]


def check_tasks_and_stats(ds: Dataset, report: Report) -> None:
    try:
        tasks = ds.tasks()
    except DatasetError as exc:
        report.problems.append(str(exc))
        tasks = []
    if ds.info.get("total_tasks") != len(tasks):
        report.problems.append(
            f"info.json total_tasks={ds.info.get('total_tasks')}, tasks.parquet has {len(tasks)}"
        )
    for e in ds.episodes:
        unknown = [t for t in e.get("tasks", []) if t not in tasks]
        if unknown:
            report.problems.append(f"episode {e['episode_index']}: tasks {unknown} not listed")
    try:
        stats = ds.stats()
    except DatasetError as exc:
        report.problems.append(str(exc))
        return
    for key in layout.STATS_FEATURES:
        absent = [n for n in STAT_NAMES if n not in stats.get(key, {})]
        if absent:
            report.problems.append(f"stats.json: {key} lacks {absent}")


def check_rows(ds: Dataset, e: dict[str, Any], report: Report) -> None:
    name = f"episode {e['episode_index']}"
    table = ds.data(e)
    n = table.num_rows
    if n != e["length"]:
        report.problems.append(f"{name}: {n} data rows, meta says length {e['length']}")
        return
    frame_index = table.column("frame_index").to_numpy()
    if not np.array_equal(frame_index, np.arange(n)):
        report.problems.append(f"{name}: frame_index is not 0..{n - 1}")
    timestamp = table.column("timestamp").to_numpy()
    if not np.allclose(timestamp, frame_index / ds.fps, atol=1e-4):
        report.problems.append(f"{name}: timestamp != frame_index / fps")
    index = table.column("index").to_numpy()
    if not np.array_equal(index, np.arange(e["dataset_from_index"], e["dataset_to_index"])):
        report.problems.append(f"{name}: index does not run dataset_from..to_index")
    for key in (layout.STATE_KEY, layout.ACTION_KEY):
        values = vectors(table.column(key))
        if not np.isfinite(values).all():
            report.problems.append(f"{name}: {key} has NaN or inf")


def check_videos(ds: Dataset, e: dict[str, Any], report: Report) -> None:
    name = f"episode {e['episode_index']}"
    for key in layout.IMAGE_KEYS:
        path = ds.video_path(e, key)
        try:
            probe = probe_video(path)
        except DatasetError as exc:
            report.problems.append(f"{name}: {exc}")
            continue
        span = e[f"videos/{key}/to_timestamp"] - e[f"videos/{key}/from_timestamp"]
        expected = round(span * ds.fps)
        if probe["frames"] != e["length"] or expected != e["length"]:
            report.problems.append(
                f"{name}: {key} has {probe['frames']} frames ({expected} by its time span), "
                f"data has {e['length']} rows"
            )
        spec = ds.info["features"][key]
        if [probe["height"], probe["width"]] != spec["shape"][:2]:
            report.problems.append(f"{name}: {key} size differs from info.json")


def check_joints(ds: Dataset, e: dict[str, Any], report: Report) -> None:
    name = f"episode {e['episode_index']}"
    try:
        record = ds.joints_1khz(e)
    except DatasetError as exc:
        report.problems.append(f"{name}: {exc}")
        return
    if len(record.joints) != e["joints_1khz/length"]:
        report.problems.append(f"{name}: 1 kHz record has {len(record.joints)} rows")
    fi = record.frame_index
    if len(fi) and (fi.min() < 0 or fi.max() >= e["length"] or np.any(np.diff(fi) < 0)):
        report.problems.append(f"{name}: 1 kHz frame_index outside 0..{e['length'] - 1}")


def validate(root: Path) -> Report:
    """Validate the dataset at ``root``; never raises for a broken dataset (see the report)."""
    report = Report(str(root))
    try:
        ds = Dataset(root)
    except DatasetError as exc:
        report.problems.append(str(exc))
        return report
    for check in (check_info, check_episodes, check_tasks_and_stats):
        check(ds, report)
    for episode in ds.episodes:
        for check in (check_rows, check_videos, check_joints):
            try:
                check(ds, episode, report)
            except (DatasetError, KeyError) as exc:
                report.problems.append(f"episode {episode.get('episode_index')}: {exc!r}")
    return report
