"""The policy server's logic: observation in, chunk out, bad observations refused.

No zenoh here: :mod:`services.policy.serving.main` declares the queryable and calls a
:class:`ChunkServer`. The server is stateless (the observation carries the embedding), so any
number of replicas can serve one robot.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from bivla.errors import RequestError
from bivla.joints import N_JOINTS
from bivla.messages import ActionChunk, Frame, FrameEncoding, Observation
from services.policy.errors import ObservationError

log = logging.getLogger(__name__)


class ChunkServer:
    """Wraps a loaded :class:`~services.policy.inference.Policy` as a request handler.

    Calls are serialised (one model, one inference at a time); ``served`` and ``refused``
    count requests; ``last_ms`` is the last inference time.
    """

    def __init__(self, policy) -> None:
        self.policy = policy
        self.served = 0
        self.refused = 0
        self.last_ms = 0.0
        self._lock = threading.Lock()

    def __call__(self, observation: Observation, key: str = "") -> ActionChunk:
        with self._lock:
            try:
                chunk = self.policy.predict(observation)
            except ObservationError as exc:
                self.refused += 1
                raise RequestError(f"observation refused: {exc}", code="bad_request") from None
            self.served += 1
            self.last_ms = chunk.inference_ms
            return chunk

    def warm_up(self, repeats: int = 3) -> float:
        """Run a few inferences on a synthetic observation (first calls are slow); returns the
        last one's time in ms."""
        observation = synthetic_observation(self.policy.config)
        start = time.perf_counter()
        for _ in range(repeats):
            start = time.perf_counter()
            self.policy.predict(observation)
        return (time.perf_counter() - start) * 1e3


def synthetic_observation(config) -> Observation:
    """A valid observation for ``config`` (grey frames at its image size, zero state)."""
    width, height = config.image_size
    frame = Frame(
        time=0.0,
        seq=0,
        camera="overhead",
        encoding=FrameEncoding.RAW,
        width=width,
        height=height,
        data=bytes(width * height * 3),
    )
    embedding = None
    if config.use_language:
        embedding = np.full(config.text_dim, 1.0 / np.sqrt(config.text_dim), np.float32)
    return Observation(
        robot="warm-up",
        episode="warm-up",
        seq=0,
        time=0.0,
        follower=np.zeros((3, N_JOINTS)),
        overhead=frame,
        gripper=frame.replace(camera="gripper"),
        instruction="warm up",
        embedding=embedding,
        encoder=config.encoder,
    )
