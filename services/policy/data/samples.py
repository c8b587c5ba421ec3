"""What training reads: the DABI dataset's sample contract, a resumable sampler, collation.

A sample (``services.recorder``'s ``DabiDataset`` serves them; :mod:`.synthetic` makes fakes) is a
dict: ``observation.state`` float32 (15,), ``observation.images.<camera>`` float32 (3, H, W) in
[0, 1], ``action`` float32 (k, 15), ``action_is_pad`` bool (k,), ``task`` str,
``episode_index`` int, ``offset`` int; optionally ``dataset_index`` and ``frame_index`` int
(which camera frame: see :mod:`.feature_cache`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import torch

from services.policy.configuration import PolicyConfig
from services.policy.modeling.act import PolicyBatch
from services.policy.processing import ACTION_KEY, STATE_KEY, NormStats
from services.recorder.errors import DatasetError


class SampleDataset(Protocol):
    """The duck type training needs (a map-style torch Dataset of DABI samples)."""

    def __len__(self) -> int: ...

    def __getitem__(self, index: int) -> Mapping[str, Any]: ...


class StepSampler:
    """Batch indices for steps ``start..steps-1``: one seeded permutation per epoch, so a
    resumed run draws the same batches an uninterrupted one would have.

    Args:
        size: dataset length. batch_size: samples per step. seed: permutation seed.
        start: first step to yield. steps: total steps (exclusive end).
    """

    def __init__(self, size: int, batch_size: int, seed: int, start: int, steps: int) -> None:
        if size < 1:
            raise DatasetError("the training dataset is empty")
        self.size, self.batch_size, self.seed = size, batch_size, seed
        self.start, self.steps = start, steps
        self._perms: dict[int, np.ndarray] = {}

    def _index(self, position: int) -> int:
        epoch, within = divmod(position, self.size)
        if epoch not in self._perms:
            self._perms = {epoch: np.random.default_rng([self.seed, epoch]).permutation(self.size)}
        return int(self._perms[epoch][within])

    def __len__(self) -> int:
        return max(0, self.steps - self.start)

    def __iter__(self) -> Iterator[list[int]]:
        for step in range(self.start, self.steps):
            first = step * self.batch_size
            yield [self._index(first + j) for j in range(self.batch_size)]


def as_list(samples: list[Any]) -> list[Any]:
    """DataLoader ``collate_fn`` that keeps samples as they are (collated in the main process)."""
    return samples


def _stack(samples: Sequence[Mapping[str, Any]], key: str) -> torch.Tensor:
    try:
        return torch.stack([torch.as_tensor(np.asarray(s[key])) for s in samples])
    except KeyError as exc:
        raise DatasetError(f"dataset sample has no {key!r} field") from exc


def collate(
    samples: Sequence[Mapping[str, Any]], config: PolicyConfig, stats: NormStats,
    embeddings: Mapping[str, np.ndarray] | None, device: torch.device,
) -> PolicyBatch:  # fmt: skip
    """Samples -> a normalised :class:`PolicyBatch` on ``device``.

    ``embeddings`` maps each task string to its (D,) embedding (bi-vla); ``None`` for bi-act.
    """
    state = (_stack(samples, STATE_KEY).float() - torch.from_numpy(stats.state_mean)) / (
        torch.from_numpy(stats.state_std)
    )
    actions = (_stack(samples, ACTION_KEY).float() - torch.from_numpy(stats.action_mean)) / (
        torch.from_numpy(stats.action_std)
    )
    images = torch.stack(
        [_stack(samples, f"observation.images.{cam}").float() for cam in config.cameras], dim=1
    )
    if actions.shape[1] != config.chunk_size:
        raise DatasetError(
            f"dataset chunks have {actions.shape[1]} rows, model k={config.chunk_size}"
        )
    text = None
    if config.use_language:
        if embeddings is None:
            raise DatasetError("bi-vla training needs an embedding per task")
        text = torch.from_numpy(np.stack([_embedding(embeddings, s["task"]) for s in samples]))
    is_pad = _stack(samples, "action_is_pad").bool()
    batch = PolicyBatch(state, images, text, actions, is_pad)
    return PolicyBatch(*(t.to(device) if t is not None else None for t in vars(batch).values()))


def _embedding(embeddings: Mapping[str, np.ndarray], task: str) -> np.ndarray:
    if task not in embeddings:
        raise DatasetError(f"no embedding for task {task!r}; known: {sorted(embeddings)}")
    return np.asarray(embeddings[task], dtype=np.float32)
