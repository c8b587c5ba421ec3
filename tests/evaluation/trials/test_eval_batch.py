"""Trials side by side: turn-taking, one batch per query round, errors kept to their slot."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bivla.messages import ActionChunk, Frame, FrameEncoding, Observation
from services.evaluation.trials.batch import BatchedPolicy, SlotsStopped, run_side_by_side
from services.evaluation.trials.results import TrialSpec
from services.evaluation.trials.trial import TrialRunner
from services.policy.errors import ObservationError

ROOT = Path(__file__).resolve().parents[3]


FRAME = Frame(time=0.0, seq=0, camera="overhead", encoding=FrameEncoding.RAW, width=2,
              height=1, data=bytes(6))  # fmt: skip


def _observation(slot: int, seq: int) -> Observation:
    return Observation(robot=f"r{slot}", episode="e", seq=seq, time=0.0,
                       follower=np.zeros((3, 5)), overhead=FRAME,
                       gripper=FRAME.replace(camera="gripper"))  # fmt: skip


class FakePolicy:
    """Records each forward pass's robots, in order; refuses observations of robot ``bad``."""

    encoder = None
    config = None

    def __init__(self, bad: str = "") -> None:
        self.bad, self.passes = bad, []

    def prepare(self, observation: Observation) -> str:
        if observation.robot == self.bad:
            raise ObservationError(f"{observation.robot} does not fit")
        return observation.robot

    def predict_prepared(self, prepared: list[tuple[Observation, Any]]) -> list[ActionChunk]:
        self.passes.append([inputs for _, inputs in prepared])
        return [ActionChunk(seq=o.seq, time=o.time, dt=0.01, actions=np.zeros((2, 15)),
                            model_id="fake") for o, _ in prepared]  # fmt: skip


def _run_slots(shared: BatchedPolicy, queries: list[int], work=None) -> dict[int, list]:
    """Slot s asks ``queries[s]`` times (calling ``work`` between), then leaves."""
    got: dict[int, list] = {s: [] for s in range(len(queries))}

    def slot(number: int) -> None:
        try:
            shared.enter(number)
            for seq in range(queries[number]):
                if work is not None:
                    work()
                try:
                    got[number].append(shared.predict(_observation(number, seq), number).seq)
                except ObservationError as exc:
                    got[number].append(str(exc))
        except SlotsStopped:
            got[number].append("stopped")
        finally:
            shared.leave(number)

    threads = [threading.Thread(target=slot, args=(n,)) for n in range(len(queries))]
    for thread in reversed(threads):  # start order must not matter
        thread.start()
    for thread in threads:
        thread.join(10)
        assert not thread.is_alive(), "a slot hung"
    return got


def test_each_pass_holds_one_query_of_every_running_slot_in_slot_order() -> None:
    policy = FakePolicy()
    got = _run_slots(BatchedPolicy(policy, 3), [3, 1, 2])
    assert got == {0: [0, 1, 2], 1: [0], 2: [0, 1]}
    assert policy.passes == [["r0", "r1", "r2"], ["r0", "r2"], ["r0"]]


def test_only_one_slot_simulates_at_a_time() -> None:
    running, most, lock = [0], [0], threading.Lock()

    def work() -> None:
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
        threading.Event().wait(0.002)  # a stretch of "simulation" the others could overlap
        with lock:
            running[0] -= 1

    _run_slots(BatchedPolicy(FakePolicy(), 4), [5, 5, 5, 5], work)
    assert most[0] == 1


def test_a_bad_observation_fails_only_its_own_slot() -> None:
    policy = FakePolicy(bad="r1")
    got = _run_slots(BatchedPolicy(policy, 2), [2, 2])
    assert got[0] == [0, 1]
    assert got[1] == ["r1 does not fit"] * 2
    assert policy.passes == [["r0"], ["r0"]]


def test_stop_wakes_a_slot_waiting_for_the_others() -> None:
    shared = BatchedPolicy(FakePolicy(), 2)  # slot 1 never comes: slot 0 would wait forever
    threading.Timer(0.2, shared.stop).start()
    shared.enter(0)
    with pytest.raises(SlotsStopped):
        shared.predict(_observation(0, 0), 0)
    with pytest.raises(SlotsStopped):
        shared.enter(1)


@pytest.mark.slow
def test_side_by_side_trials_are_the_same_run_to_run() -> None:
    """The shipped checkpoint, 4 short trials on 2 slots, twice: the same trials each time,
    and the same as one at a time."""
    from services.policy.inference import Policy

    policy = Policy.load(ROOT / "checkpoints" / "bi-vla-default")
    specs = [TrialSpec(c, s, f"put ball {c}ward") for s in (100, 101) for c in ("up", "down")]

    def make_runner(slot_policy: Any) -> TrialRunner:
        return TrialRunner(slot_policy, "two-target", time_limit=1.0)

    runs = []
    for _ in range(2):
        results = []
        shared = run_side_by_side(policy, specs, 2, make_runner, results.append)
        runs.append(sorted((r.seed, r.condition, r.joints.follower[-1]) for r in results))
        assert shared.batches[:3] == [2, 2, 2]
    assert len(runs[0]) == 4 and runs[0] == runs[1]
    # and each trial is the one it would be alone: a batch's rows do not depend on each other
    alone = make_runner(policy)
    try:
        single = sorted((r.seed, r.condition, r.joints.follower[-1])
                        for r in map(alone.run, specs))  # fmt: skip
    finally:
        alone.close()
    assert single == runs[0]
