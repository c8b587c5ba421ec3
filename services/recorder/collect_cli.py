"""``bivla collect``: drive the robot through scripted-operator demonstrations and keep the
successful ones in a dataset of their own (``--out``; raw logs in ``--out/raw``)."""

from __future__ import annotations

import argparse
import threading
import time
from pathlib import Path

from bivla import keys
from bivla.bus import BusSettings, Received, Subscription, open_session
from bivla.settings import load_settings
from services.recorder.collect import CollectError, CollectionReport, Trial, collect, plan
from services.recorder.recorder import Recorder
from services.recorder.settings import RecorderSettings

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

    from services.recorder.robot_link import RobotLink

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


def _run(args: argparse.Namespace) -> int:
    tasks = [t.strip() for t in ",".join(args.task).split(",") if t.strip()]
    report = run_collection(
        load_settings(BusSettings),
        args.robot,
        tasks,
        args.per_condition,
        Path(args.out),
        args.seed,
        args.timeout,
        progress=not args.no_progress,
    )
    print(report.summary())
    print(f"dataset: {args.out}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "collect", help="collect successful scripted-operator demonstrations into a dataset"
    )
    parser.add_argument(
        "--task",
        action="append",
        required=True,
        help="task name; repeat or comma-separate for Mix (two-target,two-source)",
    )
    parser.add_argument(
        "--per-condition",
        type=int,
        required=True,
        help="successful demos per condition (Up and Down); the paper uses 3, Mix 1",
    )
    parser.add_argument("--out", required=True, help="dataset folder to write")
    parser.add_argument("--seed", type=int, default=0, help="first scene seed")
    parser.add_argument("--robot", default=keys.DEFAULT_ROBOT)
    parser.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        help="wall seconds to wait for one episode's outcome",
    )
    parser.add_argument("--no-progress", action="store_true")
    parser.set_defaults(func=_run)
