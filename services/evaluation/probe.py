"""Language probe: does the instruction change what the policy does, in closed loop?

One lockstep trial is driven by the policy under its own instruction; at every chunk query the
same observation is also answered under each alternative instruction (the robot never executes
those chunks). The per-query gap between the driving chunk and each alternative one says how
much the instruction moves the policy at that moment of the task: a policy that ignores
language shows gaps near zero everywhere, a language-grounded one shows them where the task
branches (on Two-Target: after the pick).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from bivla.joints import JOINT_NAMES, N_JOINTS
from bivla.messages import ActionChunk, Observation
from services.evaluation.errors import EvaluationError

ANGLES: Final = slice(0, N_JOINTS)
"""Columns of a chunk row (and of ``follower[0]``) holding the joint angles, rad (gripper m)."""


@dataclass
class ProbeQuery:
    """One chunk query of the probed trial.

    Attributes:
        time: sim time of the observation, s. follower: (5,) follower angles (rad; gripper m).
        chunks: instruction -> (k, 5) predicted leader angles; the driving instruction first.
    """

    time: float
    follower: NDArray[np.float64]
    chunks: dict[str, NDArray[np.float64]]

    def gap(self, driving: str, other: str) -> NDArray[np.float64]:
        """(5,) largest |angle difference| over the chunk's rows between two instructions."""
        return np.abs(self.chunks[other] - self.chunks[driving]).max(axis=0)


@dataclass
class ProbingPolicy:
    """Wraps a policy: answers with the driving instruction's chunk, records the alternatives.

    Args:
        policy: anything with ``predict(Observation) -> ActionChunk`` and ``encoder``.
        alternatives: instruction text -> its ``(D,)`` embedding by the policy's encoder.
    """

    policy: Any
    alternatives: Mapping[str, NDArray[np.float32]]
    queries: list[ProbeQuery] = field(default_factory=list)

    @property
    def encoder(self) -> str | None:
        return self.policy.encoder

    def predict(self, observation: Observation) -> ActionChunk:
        chunk = self.policy.predict(observation)
        chunks = {observation.instruction: chunk.actions[:, ANGLES]}
        for text, embedding in self.alternatives.items():
            other = dataclasses.replace(observation, instruction=text, embedding=embedding)
            chunks[text] = self.policy.predict(other).actions[:, ANGLES]
        follower = np.asarray(observation.follower[0], dtype=np.float64)
        self.queries.append(ProbeQuery(observation.time, follower, chunks))
        return chunk


def alternative_embeddings(
    encoder: str | None, driving: str, others: Sequence[str], embed: Callable[[str, str], Any]
) -> dict[str, NDArray[np.float32]]:
    """Embeddings of the alternative instructions ``others`` (not ``driving``, no repeats).

    Raises:
        EvaluationError: the policy takes no language (bi-act), or nothing is left to compare.
    """
    if encoder is None:
        raise EvaluationError("this policy takes no instruction (bi-act): nothing to probe")
    texts = [t for t in dict.fromkeys(others) if t != driving]
    if not texts:
        raise EvaluationError(f"no alternative instruction to {driving!r}; pass --instruction")
    return {t: np.asarray(embed(encoder, t), dtype=np.float32) for t in texts}


def gap_summary(queries: Sequence[ProbeQuery], driving: str) -> dict[str, dict[str, list]]:
    """Per alternative: ``max`` and ``median`` over queries of :meth:`ProbeQuery.gap`, (5,)
    each, rad (gripper m), in :data:`JOINT_NAMES` order."""
    if not queries:
        return {}
    summary = {}
    for other in list(queries[0].chunks)[1:]:
        gaps = np.stack([q.gap(driving, other) for q in queries])
        summary[other] = {
            "max": [round(float(v), 4) for v in gaps.max(axis=0)],
            "median": [round(float(v), 4) for v in np.median(gaps, axis=0)],
        }
    return summary


def probe_report(queries: Sequence[ProbeQuery], driving: str) -> dict[str, Any]:
    """JSON-ready queries (chunk ends only) and the gap summary."""
    rows = [
        {
            "time": round(q.time, 3),
            "follower": [round(float(v), 4) for v in q.follower],
            "chunk_end": {t: [round(float(v), 4) for v in c[-1]] for t, c in q.chunks.items()},
        }
        for q in queries
    ]
    return {"joints": list(JOINT_NAMES), "queries": rows, "gaps": gap_summary(queries, driving)}
