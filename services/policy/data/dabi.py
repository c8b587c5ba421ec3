"""DABI: Data Augmentation for Bilateral control-based Imitation learning.

Each episode's 1 kHz record yields 10 sequences at 100 Hz: offset ``o`` (ms) takes the 1 kHz
rows ``o, o+10, o+20, ...``; the image paired with 1 kHz row ``j`` is the 100 Hz frame
``frame_index[j]`` (``= j // 10`` when nothing was lost). :class:`DabiDataset` serves
(observation, action chunk) samples from every sequence of every episode.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset as TorchDataset

from services.policy.processing import NormStats
from services.recorder.dataset import layout
from services.recorder.dataset.reader import Dataset
from services.recorder.dataset.stats import Stats, vector_stats
from services.recorder.dataset.video import decode_video
from services.recorder.errors import DatasetError

STRIDE = 10
"""1 kHz samples per 100 Hz step."""
MAX_OFFSETS = STRIDE
"""The most DABI offsets an episode has (one per 1 kHz row of a 100 Hz step)."""


def sequence_rows(n_samples: int, offset: int) -> np.ndarray:
    """1 kHz row indices of the offset-``offset`` sequence of an ``n_samples`` record."""
    if not 0 <= offset < STRIDE:
        raise ValueError(f"DABI offset must be in 0..{STRIDE - 1} ms, got {offset}")
    return np.arange(offset, n_samples, STRIDE)


@dataclass
class DabiEpisode:
    """One episode in memory.

    Attributes:
        episode_index: index in its dataset. task: instruction text.
        leader, follower: ``(N, 15)`` float32 1 kHz states.
        frame_index: ``(N,)`` the 100 Hz frame of each 1 kHz row.
        images: camera -> ``(F, H, W, 3)`` uint8, decoded once at the training size.
    """

    episode_index: int
    task: str
    leader: np.ndarray
    follower: np.ndarray
    frame_index: np.ndarray
    images: dict[str, np.ndarray]


def load_episode(ds: Dataset, row: dict[str, Any], image_size: tuple[int, int] | None):
    """Read an episode's 1 kHz record and decode its videos (``image_size = (W, H)``)."""
    record = ds.joints_1khz(row)
    images = {}
    for key, camera in layout.CAMERA_OF.items():
        frames = decode_video(ds.video_path(row, key), image_size)
        first = round(row[f"videos/{key}/from_timestamp"] * ds.fps)
        images[camera] = frames[first : first + row["length"]]
        if len(images[camera]) != row["length"]:
            raise DatasetError(
                f"episode {row['episode_index']}: {key} has "
                f"{len(images[camera])} frames for {row['length']} rows"
            )
    return DabiEpisode(
        episode_index=int(row["episode_index"]),
        task=str(row["tasks"][0]),
        leader=record.joints.leader.astype(np.float32),
        follower=record.joints.follower.astype(np.float32),
        frame_index=np.minimum(record.frame_index, row["length"] - 1),
        images=images,
    )


class DabiDataset(TorchDataset):
    """(observation, action chunk) samples from DABI sequences of one or more datasets.

    Args:
        roots: dataset folders.
        chunk_size: k, the number of 100 Hz leader steps in an action chunk.
        image_size: ``(W, H)`` of the served images; ``None`` keeps the recorded size.
        offsets: DABI offsets in ms (default all ten, 0..9).
        outcomes: keep only episodes with these outcomes (e.g. ``{"success"}``); ``None``: all.
        action_start: first chunk step relative to the observation. The default 1 matches
            :class:`bivla.messages.ActionChunk` (row 0 is the leader 10 ms after the
            observation) and so the robot's chunk executor; 0 starts with the leader at the
            observation's own step (the LeRobot/ACT convention).

    A sample is a dict: ``observation.state`` float32 ``(15,)`` (follower), ``observation.
    images.{overhead,gripper}`` float32 ``(3, H, W)`` in [0, 1], ``action`` float32 ``(k, 15)``
    (leader), ``action_is_pad`` bool ``(k,)`` (steps past the end repeat the last one),
    ``task`` str, ``episode_index`` int, ``offset`` int, ``dataset_index`` int, ``frame_index`` int.
    """

    def __init__(
        self,
        roots: Sequence[Path],
        chunk_size: int,
        image_size: tuple[int, int] | None = None,
        offsets: Sequence[int] = range(STRIDE),
        outcomes: Collection[str] | None = None,
        action_start: int = 1,
    ) -> None:
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        self.chunk_size = chunk_size
        self.action_start = action_start
        self.offsets = tuple(offsets)
        self.episodes: list[DabiEpisode] = []
        self._dataset_of: list[int] = []
        for number, root in enumerate(roots):
            ds = Dataset(Path(root))
            for row in ds.episodes:
                if outcomes is None or row.get("outcome") in outcomes:
                    self.episodes.append(load_episode(ds, row, image_size))
                    self._dataset_of.append(number)
        if not self.episodes:
            raise DatasetError(f"no episodes to train on in {', '.join(map(str, roots))}")
        self._index = self._build_index()

    def _build_index(self) -> np.ndarray:
        """``(S, 3)`` rows ``(episode, offset, step)``: every step of every sequence."""
        parts = []
        for e, episode in enumerate(self.episodes):
            for offset in self.offsets:
                steps = len(sequence_rows(len(episode.leader), offset))
                parts.append(
                    np.stack([np.full(steps, e), np.full(steps, offset), np.arange(steps)], axis=1)
                )
        return np.concatenate(parts).astype(np.int64)

    def __len__(self) -> int:
        return len(self._index)

    def sample_rows(self, i: int) -> tuple[int, int, np.ndarray]:
        """``(episode, 1 kHz row of the observation, (k,) 1 kHz rows of the chunk)`` of sample
        ``i``; chunk rows past the end repeat the last row."""
        e, offset, step = (int(v) for v in self._index[i])
        rows = sequence_rows(len(self.episodes[e].leader), offset)
        chunk = np.arange(step + self.action_start, step + self.action_start + self.chunk_size)
        return e, int(rows[step]), rows[np.minimum(chunk, len(rows) - 1)]

    def __getitem__(self, i: int) -> dict[str, Any]:
        e, row, chunk_rows = self.sample_rows(i)
        episode = self.episodes[e]
        offset = int(self._index[i][1])
        step = int(self._index[i][2])
        last = len(sequence_rows(len(episode.leader), offset)) - 1
        steps = np.arange(self.chunk_size) + step + self.action_start
        sample: dict[str, Any] = {
            "observation.state": torch.from_numpy(episode.follower[row].copy()),
            "action": torch.from_numpy(episode.leader[chunk_rows]),
            "action_is_pad": torch.from_numpy(steps > last),
            "task": episode.task,
            "episode_index": episode.episode_index,
            "dataset_index": self._dataset_of[e],
            "offset": offset,
        }
        frame = int(episode.frame_index[row])
        sample["frame_index"] = frame  # which frame: training caches per-frame features
        for camera, frames in episode.images.items():
            image = torch.from_numpy(frames[frame]).permute(2, 0, 1)
            sample[f"observation.images.{camera}"] = image.to(torch.float32) / 255.0
        return sample


def normalization_stats(dataset: DabiDataset) -> dict[str, Stats]:
    """mean/std/min/max/count per feature over the DABI sequences of ``dataset``.

    ``observation.state`` (follower) and ``action`` (leader) over every 1 kHz row the offsets
    use, ``(15,)`` each; images per channel in [0, 1], ``(3, 1, 1)``. The policy trainer saves
    these with its checkpoint.
    """
    rows = [
        np.concatenate([sequence_rows(len(e.leader), o) for o in dataset.offsets])
        for e in dataset.episodes
    ]
    result = {
        "observation.state": vector_stats(
            np.concatenate([e.follower[r] for e, r in zip(dataset.episodes, rows, strict=True)]),
            quantiles=False,
        ),
        "action": vector_stats(
            np.concatenate([e.leader[r] for e, r in zip(dataset.episodes, rows, strict=True)]),
            quantiles=False,
        ),
    }
    for camera in dataset.episodes[0].images:
        pixels = (
            np.concatenate(
                [e.images[camera][:, ::2, ::2].reshape(-1, 3) for e in dataset.episodes]
            ).astype(np.float64)
            / 255.0
        )
        stats = vector_stats(pixels, quantiles=False)  # the trainer normalises by mean/std
        result[f"observation.images.{camera}"] = {
            k: (v if k == "count" else v.reshape(3, 1, 1)) for k, v in stats.items()
        }
    return result


def load_dataset(
    roots: Sequence[Path], chunk_size: int, image_size: tuple[int, int], offsets: int = MAX_OFFSETS
) -> tuple[DabiDataset, NormStats, list[str]]:
    """What ``bivla train`` trains on: the DABI samples of the dataset folders ``roots``, their
    normalisation stats and their task strings (sorted).

    Args:
        roots: LeRobotDataset v3.0 folders (the recorder's).
        chunk_size: actions per sample ``k`` (each sample's ``action`` is ``(k, 15)``).
        image_size: ``(width, height)`` px of the images a sample holds.
        offsets: how many of the 1 kHz offsets (ms) to use, clamped to 1..10 (10: the paper's
            10x augmentation).
    Raises:
        DatasetError: a folder is missing or holds no usable dataset.
    """
    missing = [str(d) for d in roots if not Path(d).is_dir()]
    if missing:
        raise DatasetError(f"dataset folder(s) not found: {', '.join(missing)}")
    used = range(max(1, min(offsets, MAX_OFFSETS)))
    dataset = DabiDataset(list(roots), chunk_size, tuple(image_size), used)
    stats = NormStats.from_mapping(normalization_stats(dataset))
    tasks = sorted({episode.task for episode in dataset.episodes})
    return dataset, stats, tasks
