"""Runs evaluation trials in worker processes (or in this process) and collects their results.

``workers >= 1`` starts that many ``python -m services.evaluation.trials.worker`` subprocesses, each
with its own simulator and policy; trials are dealt round robin; results come back as JSON lines
on their stdout. A worker that fails is reported with the tail of its stderr and the trials it
finished are kept. Ctrl-C (``KeyboardInterrupt``) stops every worker (SIGINT, then SIGKILL after
a grace period) and returns what finished. ``workers = 0`` runs the trials in this process.
"""

from __future__ import annotations

import collections
import ctypes
import dataclasses
import json
import os
import queue
import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

from bivla.errors import BivlaError
from services.evaluation.trials.results import TrialResult, TrialSpec, deal
from services.evaluation.trials.worker import Job, run_job

GRACE_S: Final = 5.0
"""Seconds a worker gets to exit after SIGINT before it is killed."""
TAIL_LINES: Final = 30
_PR_SET_PDEATHSIG: Final = 1
ROOT: Final = Path(__file__).resolve().parents[3]


@dataclass
class WorkerFailure:
    """A worker that did not finish its trials: exit code, last stderr lines, trials lost."""

    worker: int
    returncode: int | None
    stderr_tail: str
    unfinished: int

    def to_json(self) -> dict[str, object]:
        return {
            "worker": self.worker,
            "returncode": self.returncode,
            "stderr_tail": self.stderr_tail,
            "unfinished": self.unfinished,
        }


@dataclass
class PoolResult:
    """Finished trials (in completion order), failed workers, and whether Ctrl-C stopped it."""

    results: list[TrialResult] = field(default_factory=list)
    failures: list[WorkerFailure] = field(default_factory=list)
    interrupted: bool = False


OnResult = Callable[[TrialResult, int], None]
"""Called with each finished trial and the number of the worker that ran it."""


def run_trials(
    job: Job, specs: Sequence[TrialSpec], workers: int, on_result: OnResult
) -> PoolResult:
    """Run ``specs`` with ``job``'s policy and task on ``workers`` processes (0: this one)."""
    if workers <= 0:
        return _in_process(job, specs, on_result)
    return _Pool(job, deal(specs, workers), on_result).run()


def _in_process(job: Job, specs: Sequence[TrialSpec], on_result: OnResult) -> PoolResult:
    pool = PoolResult()

    def emit(result: TrialResult) -> None:
        pool.results.append(result)
        on_result(result, 0)

    local = dataclasses.replace(job, trials=list(specs))
    try:
        run_job(local, emit)
    except KeyboardInterrupt:
        pool.interrupted = True
    except BivlaError as exc:
        pool.failures.append(WorkerFailure(0, None, str(exc), len(specs) - len(pool.results)))
    return pool


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the evaluation dies, so no worker outlives it."""
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def worker_env() -> dict[str, str]:
    """The environment of a worker: one thread per math library, this checkout importable."""
    env = dict(os.environ)
    env.update({"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"})
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    return env


class _Worker:
    """One worker subprocess, its stdout lines fed to a shared queue and its stderr tail kept."""

    def __init__(self, number: int, job: Job, lines: queue.Queue) -> None:
        self.number, self.expected, self.finished = number, len(job.trials), 0
        self.tail: collections.deque[str] = collections.deque(maxlen=TAIL_LINES)
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "services.evaluation.trials.worker",
                "--worker",
                str(number),
                "--policy",
                job.policy,
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            bufsize=1,
            env=worker_env(),
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        threading.Thread(target=self._read, args=(lines,), daemon=True).start()
        self._err = threading.Thread(target=self._read_stderr, daemon=True)
        self._err.start()
        assert self.process.stdin is not None
        try:
            self.process.stdin.write(json.dumps(job.to_json()))
            self.process.stdin.close()
        except BrokenPipeError:
            pass  # it died at start-up: failure() reports its stderr

    def _read(self, lines: queue.Queue) -> None:
        for line in self.process.stdout:  # type: ignore[union-attr]
            lines.put((self.number, line))
        lines.put((self.number, None))

    def _read_stderr(self) -> None:
        for line in self.process.stderr:  # type: ignore[union-attr]
            self.tail.append(line.rstrip())

    def failure(self) -> WorkerFailure | None:
        """Why this worker failed (after it ended), or ``None`` when it finished its trials."""
        returncode = self.process.wait()
        self._err.join(2.0)
        if returncode == 0 and self.finished == self.expected:
            return None
        tail = "\n".join(self.tail) or "(no output on stderr)"
        return WorkerFailure(self.number, returncode, tail, self.expected - self.finished)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)


class _Pool:
    def __init__(self, job: Job, shares: list[list[TrialSpec]], on_result: OnResult) -> None:
        self.job, self.shares, self.on_result = job, shares, on_result
        self.lines: queue.Queue = queue.Queue()
        self.result = PoolResult()

    def run(self) -> PoolResult:
        workers: list[_Worker] = []
        try:
            for number, share in enumerate(self.shares):
                job = dataclasses.replace(self.job, trials=share, threads=1, worker=number)
                workers.append(_Worker(number, job, self.lines))
            self._collect(workers)
        except KeyboardInterrupt:
            self.result.interrupted = True
            self._stop(workers)
        return self.result

    def _collect(self, workers: list[_Worker]) -> None:
        running = len(workers)
        while running:
            try:
                number, line = self.lines.get(timeout=0.5)  # wakes up for Ctrl-C
            except queue.Empty:
                continue
            worker = workers[number]
            if line is None:
                running -= 1
                failure = worker.failure()
                if failure is not None:
                    self.result.failures.append(failure)
                continue
            self._line(worker, line)

    def _line(self, worker: _Worker, line: str) -> None:
        try:
            message = json.loads(line)
        except json.JSONDecodeError:
            worker.tail.append(line.rstrip())  # a stray print: keep it for the report
            return
        if isinstance(message, dict) and message.get("type") == "trial":
            result = TrialResult.from_json(message["result"])
            worker.finished += 1
            self.result.results.append(result)
            self.on_result(result, worker.number)

    def _stop(self, workers: list[_Worker]) -> None:
        for worker in workers:
            worker.stop()
        for worker in workers:
            try:
                worker.process.wait(GRACE_S)
            except subprocess.TimeoutExpired:
                os.killpg(worker.process.pid, signal.SIGKILL)
                worker.process.wait()
        while not self.lines.empty():  # trials that finished while we stopped
            number, line = self.lines.get_nowait()
            if line is not None:
                self._line(workers[number], line)
