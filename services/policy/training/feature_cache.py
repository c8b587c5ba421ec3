"""The backbone's lower-trunk output, computed once per camera frame for a whole training run.

With ``frozen_blocks > 0`` the stem and the first blocks of the image encoder have fixed weights,
no FiLM and frozen batch norm, so their output depends on the image alone. DABI serves every
100 Hz frame in about ten samples (one per 1 kHz offset), so a run meets each frame many times:
the first time, its features are computed (no gradient); afterwards they are looked up. Exact:
the same convolutions on the same pixels, only not repeated.

A frame is known by its sample's ``dataset_index``, ``episode_index`` and ``frame_index``; a
sample without them (a user's own dataset class) is computed every time. Augmented images
(``image_shift``, ``paint_balls``) change every step, so training does not use the cache then.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import torch

from services.policy.modeling.backbone import FilmEfficientNet

log = logging.getLogger(__name__)

FrameKey = tuple[int, int, int]
"""(dataset_index, episode_index, frame_index) of a sample's camera frames."""


def frame_key(sample: Mapping[str, Any]) -> FrameKey | None:
    """The frame a sample's images come from, or ``None`` when the sample does not say."""
    try:
        return (
            int(sample.get("dataset_index", 0)),
            int(sample["episode_index"]),
            int(sample["frame_index"]),
        )
    except (KeyError, TypeError, ValueError):
        return None


class LowerFeatureCache:
    """Lower-trunk features of every frame seen so far, up to ``limit_mb`` MiB (then the
    frames not yet stored are computed each time they come).

    Args:
        backbone: the model's image encoder (its ``lower`` part is used, under ``no_grad``).
        limit_mb: memory bound of the stored features, MiB.
    """

    def __init__(self, backbone: FilmEfficientNet, limit_mb: int) -> None:
        self.backbone = backbone
        self.limit_bytes = limit_mb * 2**20
        self._store: dict[FrameKey, torch.Tensor] = {}
        self.bytes = 0
        self.hits = 0
        self.misses = 0
        self._warned = False

    def features(
        self, samples: Sequence[Mapping[str, Any]], images: torch.Tensor
    ) -> torch.Tensor | None:
        """Lower-trunk features (B, N_cam, C, h, w) of ``images`` (B, N_cam, 3, H, W), the
        images of ``samples`` in order; ``None`` when a sample has no frame identity."""
        keys = [frame_key(s) for s in samples]
        if any(k is None for k in keys):
            return None
        rows: list[torch.Tensor | None] = [self._store.get(k) for k in keys]  # type: ignore[arg-type]
        missing = [i for i, row in enumerate(rows) if row is None]
        self.hits += len(rows) - len(missing)
        self.misses += len(missing)
        if missing:
            with torch.no_grad():
                fresh = self.backbone.lower(images[missing].flatten(0, 1))
            fresh = fresh.unflatten(0, (len(missing), images.shape[1]))
            for i, row in zip(missing, fresh, strict=True):
                rows[i] = row
                self._keep(keys[i], row)  # type: ignore[arg-type]
        return torch.stack(rows)  # type: ignore[arg-type]

    def _keep(self, key: FrameKey, row: torch.Tensor) -> None:
        size = row.numel() * row.element_size()
        if key in self._store:  # the same frame twice in one batch
            return
        if self.bytes + size > self.limit_bytes:
            if not self._warned:
                log.warning(
                    "feature cache full (%d MiB, feature_cache_mb): later frames are computed "
                    "each time",
                    self.limit_bytes // 2**20,
                )
                self._warned = True
            return
        self._store[key] = row.clone()  # not a view of the batch's tensor
        self.bytes += size

    def hit_rate(self) -> float:
        """Share of frames looked up rather than computed, so far."""
        total = self.hits + self.misses
        return self.hits / total if total else 0.0
