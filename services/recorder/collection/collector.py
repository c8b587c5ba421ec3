"""Collecting demonstrations over the network: a recorder of its own and a link to the robot on
one Zenoh session, driving :func:`services.recorder.collection.collect.collect`; the successful
episodes go to a dataset of their own (``out``; raw logs in ``out/raw``). ``bivla collect`` and
``bivla reproduce`` call :func:`run_collection`."""

from __future__ import annotations

import threading
import time
from pathlib import Path

from bivla import keys
from bivla.bus import BusSettings, Received, Subscription, open_session
from services.recorder.collection.collect import (
    CollectError,
    CollectionReport,
    Trial,
    collect,
    plan,
)
from services.recorder.recording.recorder import Recorder
from services.recorder.recording.settings import RecorderSettings

WRITE_TIMEOUT_S = 300.0


class _Poller:
    """Calls ``recorder.poll()`` every 50 ms on a thread (collect() blocks the caller)."""

    def __init__(self, recorder: Recorder) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(recorder,), daemon=True)
        self._thread.start()

    def _run(self, recorder: Recorder) -> None:
        while not self._stop.wait(0.05):
            recorder.poll()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)


def _wait_written(recorder: Recorder, report: CollectionReport, timeout: float) -> None:
    wanted = {t.episode_id for t in report.kept}
    deadline = time.monotonic() + timeout
    while not wanted <= set(recorder.episode_ids()):
        if time.monotonic() > deadline:
            missing = sorted(wanted - set(recorder.episode_ids()))
            raise CollectError(f"episodes {missing} were not written within {timeout:g} s")
        time.sleep(0.05)


def run_collection(
    bus: BusSettings,
    robot: str,
    tasks: list[str],
    per_condition: int,
    out: Path,
    seed: int = 0,
    timeout: float = 120.0,
    progress: bool = True,
) -> CollectionReport:
    """Collect ``per_condition`` successful demos of every task x condition into ``out``.

    Raises:
        CollectError: the robot refused, a slot ran out of attempts, or writing failed.
        StorageError: ``out`` is not writable.
    """
    from tqdm import tqdm

    slots = plan(tasks, per_condition)
    settings = RecorderSettings(
        root=out, dataset_dir=out, raw_dir=out / "raw", robot=robot, only_success=True
    )
    recorder = Recorder(settings)
    poller = _Poller(recorder)
    bar = tqdm(total=sum(s.count for s in slots), unit="demo", disable=not progress)

    def on_trial(trial: Trial, report: CollectionReport) -> None:
        bar.update(len(report.kept) - bar.n)
        bar.set_postfix(discarded=len(report.discarded), last=trial.outcome or "none")

    from services.recorder.collection.robot_link import RobotLink

    try:
        with (
            open_session(bus) as session,
            Subscription(
                session,
                keys.robot_wildcard(robot),
                lambda r: _deliver(recorder, r),
                capacity=settings.queue_capacity,
            ),
            RobotLink(session, robot) as link,
        ):
            time.sleep(0.2)  # let the subscriptions reach the robot through the router
            report = collect(link, slots, seed, timeout=timeout, on_trial=on_trial)
            _wait_written(recorder, report, WRITE_TIMEOUT_S)
    finally:
        bar.close()
        poller.close()
        recorder.close(timeout=WRITE_TIMEOUT_S)
    return report


def _deliver(recorder: Recorder, received: Received) -> None:
    recorder.on_message(received.key, received.message, received.received_at, received.payload)
