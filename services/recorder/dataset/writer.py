"""Append episodes to a LeRobotDataset v3.0 folder, atomically.

An episode's own files are written first (each to a temporary name, then renamed); the
episode becomes part of the dataset only when ``meta/episodes`` (the commit point) is replaced
by a version that lists it. ``info.json``, ``stats.json`` and ``tasks.parquet`` are derived from
``meta/episodes`` and rewritten after it; :meth:`DatasetWriter.repair` (run at every open)
re-derives them and deletes files no committed episode refers to, so a crash at any moment
leaves a dataset that loads with every committed episode.
"""

from __future__ import annotations

import json
import logging
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from services.recorder.dataset import layout, stats
from services.recorder.dataset.card import dataset_card
from services.recorder.dataset.episode_files import data_table, write_episode_files
from services.recorder.dataset.video import codec_name
from services.recorder.episode.align import AlignedEpisode
from services.recorder.errors import DatasetError, EpisodeError
from services.recorder.storage import (
    TMP_SUFFIX,
    check_writable,
    write_json,
    write_parquet,
    write_text,
)

log = logging.getLogger(__name__)


def episode_stats(
    ep: AlignedEpisode, episode_index: int, first_index: int, task_index: int
) -> dict[str, stats.Stats]:
    """The episode's stats of every feature in ``layout.STATS_FEATURES`` (the default features
    from the very columns ``data/*.parquet`` gets)."""
    result = {
        layout.STATE_KEY: stats.vector_stats(ep.state),
        layout.ACTION_KEY: stats.vector_stats(ep.action),
    }
    for key, camera in layout.CAMERA_OF.items():
        result[key] = stats.image_stats(ep.images[camera])
    table = data_table(ep, episode_index, first_index, task_index)
    for name in layout.INDEX_FEATURES:
        result[name] = stats.scalar_stats(table.column(name).to_numpy())
    return result


def tasks_table(tasks: list[str]) -> pa.Table:
    """``meta/tasks.parquet``: ``task_index`` with the task string as the (pandas) index."""
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": tasks})
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    return table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)})


def _project_columns(ep: AlignedEpisode, index: int) -> dict[str, Any]:
    """Extra ``meta/episodes`` columns: the robot's episode id, scene, outcome, 1 kHz record."""
    info = ep.info
    return {
        "episode_id": info.episode_id,
        "task_name": info.task,
        "condition": info.condition,
        "seed": info.seed,
        "mode": info.mode,
        "outcome": info.outcome or "",
        "start_time": float(ep.frame_time[0]),
        "joints_1khz/length": len(ep.joints),
        "joints_1khz/path": str(layout.joints_path(Path(), index)),
    }


class DatasetWriter:
    """Appends :class:`AlignedEpisode` s to the dataset at ``root`` (thread-safe).

    Raises (constructor):
        StorageError: ``root`` cannot be created or written.
        DatasetError: ``root`` holds a dataset this writer cannot extend.
    """

    def __init__(self, root: Path, codec: str = "libx264", crf: int = 18) -> None:
        self.root = Path(root)
        self.codec = codec
        self.crf = crf
        self._lock = threading.Lock()
        check_writable(self.root)
        self._episodes: list[dict[str, Any]] = self._load_episodes()
        self.repair()

    @property
    def episodes(self) -> list[dict[str, Any]]:
        """The committed episodes' ``meta/episodes`` rows."""
        return list(self._episodes)

    def _load_episodes(self) -> list[dict[str, Any]]:
        path = self.root / layout.EPISODES_PATH
        if not path.exists():
            return []
        try:
            return pq.read_table(path).to_pylist()
        except (pa.ArrowException, OSError) as exc:
            raise DatasetError(f"cannot read {path}: {exc}") from None

    def append(self, ep: AlignedEpisode) -> int:
        """Write ``ep`` as the next episode; returns its ``episode_index``.

        Raises:
            EpisodeError: its images differ in size from the dataset's.
            StorageError: the disk is full or the folder unwritable (the dataset is unchanged).
        """
        with self._lock:
            self._check_sizes(ep)
            index = len(self._episodes)
            first = sum(int(e["length"]) for e in self._episodes)
            tasks = self._tasks()
            task_index = (
                tasks.index(ep.info.instruction) if ep.info.instruction in tasks else len(tasks)
            )
            write_episode_files(self.root, ep, index, first, task_index, self.codec, self.crf)
            row = self._episode_row(ep, index, first, task_index)
            self._commit([*self._episodes, row])
            return index

    def _check_sizes(self, ep: AlignedEpisode) -> None:
        sizes = self._image_sizes()
        for key, camera in layout.CAMERA_OF.items():
            height, width = ep.images[camera].shape[1:3]
            if sizes and sizes[key] != (width, height):
                raise EpisodeError(
                    f"{key} is {width}x{height} but the dataset's videos are "
                    f"{sizes[key][0]}x{sizes[key][1]}"
                )

    def _image_sizes(self) -> dict[str, tuple[int, int]]:
        if not self._episodes:
            return {}
        first = self._episodes[0]
        return {
            k: (first[f"videos/{k}/width"], first[f"videos/{k}/height"]) for k in layout.IMAGE_KEYS
        }

    def _tasks(self) -> list[str]:
        tasks: list[str] = []
        for episode in self._episodes:
            for task in episode["tasks"]:
                if task not in tasks:
                    tasks.append(task)
        return tasks

    def _episode_row(
        self, ep: AlignedEpisode, index: int, first: int, task_index: int
    ) -> dict[str, Any]:
        """The ``meta/episodes`` row: v3.0 columns, then this project's, then the stats."""
        chunk, file = layout.chunk_file(index)
        row: dict[str, Any] = {
            "episode_index": index,
            "tasks": [ep.info.instruction],
            "length": ep.length,
            "data/chunk_index": chunk,
            "data/file_index": file,
            "dataset_from_index": first,
            "dataset_to_index": first + ep.length,
            "meta/episodes/chunk_index": 0,
            "meta/episodes/file_index": 0,
        }
        for key, camera in layout.CAMERA_OF.items():
            height, width = ep.images[camera].shape[1:3]
            row |= {
                f"videos/{key}/chunk_index": chunk,
                f"videos/{key}/file_index": file,
                f"videos/{key}/from_timestamp": 0.0,
                f"videos/{key}/to_timestamp": ep.length / layout.FPS,
                f"videos/{key}/width": width,
                f"videos/{key}/height": height,
            }
        row |= _project_columns(ep, index)
        for feature, values in episode_stats(ep, index, first, task_index).items():
            for name, value in values.items():
                row[f"stats/{feature}/{name}"] = np.asarray(value).tolist()
        return row

    def _commit(self, episodes: list[dict[str, Any]]) -> None:
        write_parquet(self.root / layout.EPISODES_PATH, pa.Table.from_pylist(episodes))
        self._episodes = episodes
        self._write_derived()

    def _write_derived(self) -> None:
        """Rewrite tasks.parquet, stats.json and info.json from the committed episodes."""
        tasks = self._tasks()
        write_parquet(self.root / layout.TASKS_PATH, tasks_table(tasks))
        total = sum(int(e["length"]) for e in self._episodes)
        codec = codec_name(self.codec)
        feature_map = layout.features(self._image_sizes(), codec) if self._episodes else {}
        write_json(self.root / layout.STATS_PATH, stats.to_jsonable(self._dataset_stats()))
        info = layout.info_json(len(self._episodes), total, len(tasks), feature_map)
        write_json(self.root / layout.INFO_PATH, info)
        write_text(self.root / layout.CARD_PATH, dataset_card(info, self._episodes, tasks))

    def _dataset_stats(self) -> dict[str, stats.Stats]:
        if not self._episodes:
            return {}
        result = {}
        for feature in layout.STATS_FEATURES:
            # an episode written by an earlier version lacks some stats (None or absent)
            parts = [
                {
                    n: np.asarray(e[f"stats/{feature}/{n}"])
                    for n in stats.STAT_NAMES
                    if e.get(f"stats/{feature}/{n}") is not None
                }
                for e in self._episodes
            ]
            if all("count" in p for p in parts):
                result[feature] = stats.aggregate(parts)
        return result

    def repair(self) -> None:
        """Delete temporary and uncommitted files; re-derive the metadata from meta/episodes."""
        with self._lock:
            keep = {self.root / layout.EPISODES_PATH}
            for index in range(len(self._episodes)):
                keep.add(layout.data_path(self.root, index))
                keep.add(layout.joints_path(self.root, index))
                keep |= {layout.video_path(self.root, k, index) for k in layout.IMAGE_KEYS}
            for folder in ("data", "videos", "joints_1khz", "meta/episodes"):
                for path in (self.root / folder).rglob("*"):
                    if path.is_file() and (path not in keep or path.name.endswith(TMP_SUFFIX)):
                        log.warning("removing %s: not part of a committed episode", path)
                        path.unlink()
            if self._episodes or (self.root / layout.INFO_PATH).exists():
                self._write_derived()
