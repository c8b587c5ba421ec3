"""Read a LeRobotDataset v3.0 folder written by :mod:`services.recorder.dataset.writer`."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from bivla.joints import STATE_DIM
from services.recorder.dataset import layout
from services.recorder.episode.buffer import JointRecord
from services.recorder.errors import DatasetError


def _read_table(path: Path) -> pa.Table:
    if not path.exists():
        raise DatasetError(f"missing {path}")
    try:
        return pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise DatasetError(f"cannot read {path}: {exc}") from None


def vectors(column: pa.ChunkedArray | pa.Array, width: int = STATE_DIM) -> np.ndarray:
    """A list column of N rows of ``width`` numbers -> ``(N, width)`` array."""
    flat = pa.concat_arrays(column.chunks) if isinstance(column, pa.ChunkedArray) else column
    values = flat.flatten().to_numpy(zero_copy_only=False)
    if len(values) != len(flat) * width:
        raise DatasetError(f"expected {width} values per row, got {len(values)} for {len(flat)}")
    return values.reshape(len(flat), width)


@dataclass
class Joints1k:
    """The 1 kHz record of one episode: joints and ``frame_index`` ``(N,)`` (row it pairs with)."""

    joints: JointRecord
    frame_index: np.ndarray


class Dataset:
    """A dataset folder: ``info``, ``episodes`` (meta rows), ``tasks``, and per-episode loaders.

    Raises (constructor):
        DatasetError: ``meta/info.json`` or ``meta/episodes`` is missing or unreadable.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        info_path = self.root / layout.INFO_PATH
        if not info_path.exists():
            raise DatasetError(f"{self.root} is not a dataset: missing {layout.INFO_PATH}")
        try:
            self.info: dict[str, Any] = json.loads(info_path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise DatasetError(f"cannot read {info_path}: {exc}") from None
        self.episodes: list[dict[str, Any]] = _read_table(
            self.root / layout.EPISODES_PATH
        ).to_pylist()

    @property
    def fps(self) -> int:
        return int(self.info["fps"])

    def stats(self) -> dict[str, Any]:
        path = self.root / layout.STATS_PATH
        try:
            return json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise DatasetError(f"cannot read {path}: {exc}") from None

    def tasks(self) -> list[str]:
        table = _read_table(self.root / layout.TASKS_PATH)
        order = np.argsort(table.column("task_index").to_numpy())
        return [table.column("task").to_pylist()[i] for i in order]

    def data_path(self, episode: dict[str, Any]) -> Path:
        return self.root / self.info["data_path"].format(
            chunk_index=episode["data/chunk_index"], file_index=episode["data/file_index"]
        )

    def video_path(self, episode: dict[str, Any], key: str) -> Path:
        return self.root / self.info["video_path"].format(
            video_key=key,
            chunk_index=episode[f"videos/{key}/chunk_index"],
            file_index=episode[f"videos/{key}/file_index"],
        )

    def joints_path(self, episode: dict[str, Any]) -> Path:
        return self.root / episode["joints_1khz/path"]

    def data(self, episode: dict[str, Any]) -> pa.Table:
        """The episode's rows (``dataset_from_index`` .. ``dataset_to_index`` of its file)."""
        table = _read_table(self.data_path(episode))
        mask = pc.equal(table.column("episode_index"), episode["episode_index"])
        return table.filter(mask)

    def joints_1khz(self, episode: dict[str, Any]) -> Joints1k:
        table = _read_table(self.joints_path(episode))
        record = JointRecord(
            time=table.column("time").to_numpy(),
            seq=table.column("seq").to_numpy(),
            leader=vectors(table.column("leader")),
            follower=vectors(table.column("follower")),
        )
        return Joints1k(record, table.column("frame_index").to_numpy())
