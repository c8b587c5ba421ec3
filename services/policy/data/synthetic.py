"""A small synthetic DABI-shaped dataset (tests, benchmarks): no recorder, no video.

Each sample's action chunk depends on its task (instruction) and its state, and its images on
the episode, so a model can learn from it; everything is seeded and reproducible.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bivla.joints import STATE_DIM


class SyntheticDabi:
    """``size`` samples of the DABI contract (see :mod:`services.policy.data.samples`).

    Args:
        size: number of samples. chunk_size: k. image_size: (W, H).
        tasks: instruction strings, assigned round-robin. cameras: image keys.
        same_inputs: all samples share state and images (only task and target differ).
        seed: RNG seed.
    """

    def __init__(
        self, size: int = 8, chunk_size: int = 5, image_size: tuple[int, int] = (64, 36),
        tasks: tuple[str, ...] = ("put ball upward", "put ball downward"),
        cameras: tuple[str, ...] = ("overhead", "gripper"), same_inputs: bool = False,
        seed: int = 0,
    ) -> None:  # fmt: skip
        rng = np.random.default_rng(seed)
        w, h = image_size
        n_inputs = 1 if same_inputs else size
        self.tasks = tuple(tasks)
        self.cameras = tuple(cameras)
        self._states = rng.normal(0, 1, (n_inputs, STATE_DIM)).astype(np.float32)
        self._images = rng.random((n_inputs, len(cameras), 3, h, w), dtype=np.float32)
        self._targets = rng.normal(0, 1, (len(tasks), chunk_size, STATE_DIM)).astype(np.float32)
        self._pads = np.zeros((size, chunk_size), dtype=bool)
        self._pads[1::4, -1] = True
        self.size, self.same_inputs = size, same_inputs

    def __len__(self) -> int:
        return self.size

    def __getitem__(self, index: int) -> dict[str, Any]:
        if not 0 <= index < self.size:
            raise IndexError(index)
        task = index % len(self.tasks)
        item = 0 if self.same_inputs else index
        state = self._states[item]
        action = self._targets[task] + 0.5 * state[None, :]
        sample: dict[str, Any] = {
            "observation.state": state,
            "action": action.astype(np.float32),
            "action_is_pad": self._pads[index] if not self.same_inputs else self._pads[0],
            "task": self.tasks[task],
            "episode_index": index,
            "frame_index": 0,
            "offset": 0,
        }
        for c, cam in enumerate(self.cameras):
            sample[f"observation.images.{cam}"] = self._images[item, c]
        return sample
