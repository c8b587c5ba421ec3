"""Several trials side by side in one process, their chunk queries answered in one batch.

Each of ``slots`` threads owns a :class:`~.trial.TrialRunner` (its own robot,
simulator and renderer) and runs its share of the trials, dealt round robin, so which slot runs
which trial depends only on the trial list. The slots take turns: one runs its simulation until
it asks for a chunk, then hands the turn to the next; when every running slot has asked, one
forward pass answers them all, in slot order, and the first slot goes on. So only one thread
simulates at a time (no contention for the GIL or the caches), a batch holds exactly one query
of each running slot whatever the threads' timing, and the same trial list gives the same
trials run to run (lockstep determinism).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from bivla.errors import BivlaError
from bivla.messages import ActionChunk, Observation
from services.evaluation.errors import EvaluationError
from services.evaluation.trials.results import TrialResult, TrialSpec, deal
from services.evaluation.trials.trial import TrialRunner


class SlotsStopped(Exception):  # a control-flow signal, not an error to report
    """Raised in a slot's thread to unwind its trial when the run is being stopped."""


@dataclass
class _Query:
    slot: int
    observation: Observation
    inputs: Any = None
    chunk: ActionChunk | None = None
    error: BivlaError | None = None
    done: bool = False


class BatchedPolicy:
    """A policy shared by ``slots`` threads that take turns and are answered in batches.

    Args:
        policy: a loaded :class:`~services.policy.inference.Policy` (``prepare`` and
            ``predict_prepared``). slots: how many threads will query (numbered from 0).
    """

    def __init__(self, policy: Any, slots: int) -> None:
        self.policy = policy
        self.encoder = policy.encoder
        self.config = policy.config
        self._live = list(range(slots))
        self._turn = 0
        self._pending: dict[int, _Query] = {}
        self._cond = threading.Condition()
        self._stopped = False
        self.batches: list[int] = []
        """Size of every forward pass so far."""

    def enter(self, slot: int) -> None:
        """Block until it is ``slot``'s turn (call once, before the slot's first trial).

        Raises:
            SlotsStopped: :meth:`stop` was called.
        """
        with self._cond:
            self._wait(lambda: self._turn == slot)

    def predict(self, observation: Observation, slot: int) -> ActionChunk:
        """The chunk for ``observation``, once every running slot has asked (module doc).

        Raises:
            ObservationError (a BivlaError): this observation does not fit the policy.
            SlotsStopped: :meth:`stop` was called.
        """
        query = _Query(slot, observation)
        try:
            query.inputs = self.policy.prepare(observation)
        except BivlaError as exc:
            query.error = exc
        with self._cond:
            self._pending[slot] = query
            self._advance(slot)
            self._wait(lambda: query.done and self._turn == slot)
        if query.error is not None or query.chunk is None:
            raise query.error or EvaluationError("a batched query ended without a chunk")
        return query.chunk

    def leave(self, slot: int) -> None:
        """``slot`` has no trial left (or failed): stop waiting for it."""
        with self._cond:
            if slot in self._live:
                self._live.remove(slot)
                self._pending.pop(slot, None)
                self._advance(slot)

    def stop(self) -> None:
        """Wake every waiting slot with :class:`SlotsStopped`."""
        with self._cond:
            self._stopped = True
            self._cond.notify_all()

    def _wait(self, ready: Callable[[], bool]) -> None:
        while not self._stopped and not ready():
            self._cond.wait()
        if self._stopped:
            raise SlotsStopped

    def _advance(self, slot: int) -> None:
        """After ``slot`` asked or left: answer the batch if it is complete, else pass the turn
        to the next running slot that has not asked yet."""
        if not self._live:
            return
        if len(self._pending) == len(self._live):
            self._answer()
            self._turn = self._live[0]
        else:
            later = [s for s in self._live if s > slot and s not in self._pending]
            self._turn = (later or [s for s in self._live if s not in self._pending])[0]
        self._cond.notify_all()

    def _answer(self) -> None:
        queries = [self._pending[s] for s in sorted(self._pending)]
        self._pending = {}
        valid = [q for q in queries if q.error is None]
        if valid:
            self.batches.append(len(valid))
            chunks = self.policy.predict_prepared([(q.observation, q.inputs) for q in valid])
            for query, chunk in zip(valid, chunks, strict=True):
                query.chunk = chunk
        for query in queries:
            query.done = True


class _SlotPolicy:
    """What one slot's runner sees: ``predict`` and ``encoder``, tagged with its slot."""

    def __init__(self, shared: BatchedPolicy, slot: int) -> None:
        self.shared, self.slot = shared, slot
        self.encoder = shared.encoder
        self.config = shared.config
        self.runtime = getattr(shared.policy, "runtime", None)

    def predict(self, observation: Observation) -> ActionChunk:
        return self.shared.predict(observation, self.slot)


RunnerFactory = Callable[[Any], TrialRunner]
"""Builds a slot's runner around the policy object it is given."""


def run_side_by_side(
    policy: Any,
    specs: Sequence[TrialSpec],
    slots: int,
    make_runner: RunnerFactory,
    emit: Callable[[TrialResult], None],
) -> BatchedPolicy:
    """Run ``specs`` on ``slots`` threads sharing ``policy`` in batches; ``emit`` each result
    (from the slot's thread, one at a time). Returns the batcher (its ``batches`` sizes).

    Raises:
        EvaluationError (or the slot's own BivlaError): a slot failed; the others are stopped.
        KeyboardInterrupt: every slot is stopped first.
    """
    shares = deal(specs, slots)
    shared = BatchedPolicy(policy, len(shares))
    lock, errors = threading.Lock(), []

    def slot_main(number: int, share: list[TrialSpec]) -> None:
        runner = None
        try:
            shared.enter(number)
            runner = make_runner(_SlotPolicy(shared, number))
            for spec in share:
                result = runner.run(spec)
                with lock:
                    emit(result)
        except SlotsStopped:
            pass
        except Exception as exc:  # a slot's failure must stop the others, not hang them
            errors.append(exc)
            shared.stop()
        finally:
            if runner is not None:
                runner.close()
            shared.leave(number)

    threads = [
        threading.Thread(target=slot_main, args=(n, share), name=f"slot-{n}", daemon=True)
        for n, share in enumerate(shares)
    ]
    try:
        for thread in threads:
            thread.start()
        for thread in threads:
            while thread.is_alive():
                thread.join(0.2)  # wakes up for Ctrl-C
    except KeyboardInterrupt:
        shared.stop()
        for thread in threads:
            thread.join(5.0)
        raise
    if errors:
        error = errors[0]
        if isinstance(error, BivlaError):
            raise error
        raise EvaluationError(f"a trial slot failed: {type(error).__name__}: {error}") from error
    return shared
