"""One training stage of ``bivla reproduce`` as a job: in this process (``--jobs 1``), or in a
process of its own, so that ``--jobs N`` trainings run at once.

On the 2-core VM two one-thread trainings side by side each ran at about the speed of one alone
(8000 steps in 49-54 min against 54), while one training at two threads gains far less (the
estimates of :mod:`.status`): two at once about halve a full run's training time.

A process job talks to its child in JSON files only (never pickle): the parent writes
``OUT/logs/train-<model>.job.json`` (the model plan, dataset roots, settings, output folder,
resume), the child (``python -m services.evaluation.reproduce.training_jobs SPEC``) trains with
:func:`~services.evaluation.reproduce.training.train_model` and writes
``train-<model>.result.json``; its output goes to ``train-<model>.log``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import signal
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

from bivla.errors import BivlaError, ConfigError
from services.evaluation.reproduce.plan import ModelPlan, Settings

MAX_JOB_BYTES: Final = 100_000
"""Bound of a job's spec or result file (both are a few hundred bytes)."""
STOP_WAIT_S: Final = 60.0
"""How long a child may take to save its step after Ctrl-C before it is killed, s."""
LOG_TAIL_CHARS: Final = 2000


class TrainingJobError(BivlaError):
    """A training process failed, or its spec or result file is not what it should be."""


class InProcessJob:
    """Trains at once, in this process (the order of ``--jobs 1``)."""

    def __init__(
        self, model: ModelPlan, roots: Sequence[Path], settings: Settings, out: Path,
        resume: bool, logs: Path,
    ) -> None:  # fmt: skip
        from services.evaluation.reproduce.training import train_model

        self._info = train_model(model, roots, settings, out, resume)

    def done(self) -> bool:
        return True

    def result(self) -> dict[str, Any]:
        return self._info

    def stop(self) -> None:
        """Nothing runs in the background."""


class ProcessJob:
    """Trains in a child process (module docstring); ``done`` polls it."""

    def __init__(
        self, model: ModelPlan, roots: Sequence[Path], settings: Settings, out: Path,
        resume: bool, logs: Path,
    ) -> None:  # fmt: skip
        logs.mkdir(parents=True, exist_ok=True)
        self.spec = logs / f"train-{model.name}.job.json"
        self.answer = logs / f"train-{model.name}.result.json"
        self.log = logs / f"train-{model.name}.log"
        self.answer.unlink(missing_ok=True)
        self.spec.write_text(json.dumps(job_spec(model, roots, settings, out, resume), indent=1))
        command = [sys.executable, "-m", __name__, str(self.spec)]
        with self.log.open("a") as stream:
            self.process = subprocess.Popen(command, stdout=stream, stderr=subprocess.STDOUT)

    def done(self) -> bool:
        return self.process.poll() is not None

    def result(self) -> dict[str, Any]:
        """The child's result (after :meth:`done`).

        Raises:
            TrainingJobError: it exited with an error, or wrote no valid result.
        """
        code = self.process.wait()
        if code != 0 or not self.answer.is_file():
            tail = self.log.read_text(errors="replace")[-LOG_TAIL_CHARS:]
            raise TrainingJobError(
                f"the training process exited with code {code}; its log is {self.log}:\n{tail}"
            )
        return read_json(self.answer)

    def stop(self) -> None:
        """Ctrl-C to the child (it saves its current step), then kill it if it lingers."""
        if self.process.poll() is not None:
            return
        self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(STOP_WAIT_S)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def job_spec(
    model: ModelPlan, roots: Sequence[Path], settings: Settings, out: Path, resume: bool
) -> dict[str, Any]:
    """The JSON a child trains from."""
    return {"model": dataclasses.asdict(model), "roots": [str(r) for r in roots],
            "settings": settings.to_json(), "out": str(out), "resume": resume}  # fmt: skip


def parse_spec(data: dict[str, Any]) -> tuple[ModelPlan, list[Path], Settings, Path, bool]:
    """The arguments of a training from :func:`job_spec`'s JSON.

    Raises:
        TrainingJobError: a field is missing or of the wrong type.
    """
    try:
        plan = dict(data["model"])
        plan["datasets"], plan["tasks"] = tuple(plan["datasets"]), tuple(plan["tasks"])
        roots = [Path(r) for r in data["roots"]]
        return (ModelPlan(**plan), roots, Settings.from_json(data["settings"]),
                Path(data["out"]), bool(data["resume"]))  # fmt: skip
    except (KeyError, TypeError, ValueError, AttributeError, ConfigError) as exc:
        raise TrainingJobError(f"bad training job spec: {type(exc).__name__}: {exc}") from exc


def read_json(path: Path) -> dict[str, Any]:
    """A job file's JSON object.

    Raises:
        TrainingJobError: larger than :data:`MAX_JOB_BYTES`, not JSON, or not an object.
    """
    if path.stat().st_size > MAX_JOB_BYTES:
        raise TrainingJobError(f"{path}: larger than {MAX_JOB_BYTES} bytes")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise TrainingJobError(f"{path}: not JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise TrainingJobError(f"{path}: not a JSON object")
    return data


def main(argv: Sequence[str] | None = None) -> int:
    """The child: train from the spec file ``argv[0]``, write the result beside it."""
    from services.evaluation.reproduce.training import train_model

    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python -m services.evaluation.reproduce.training_jobs SPEC", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    spec = Path(args[0])
    model, roots, settings, out, resume = parse_spec(read_json(spec))
    try:
        info = train_model(model, roots, settings, out, resume)
    except KeyboardInterrupt:  # the loop saved the step it reached: a rerun resumes there
        logging.getLogger(__name__).info("interrupted: %s resumes from its last save", out)
        return 130
    answer = spec.with_name(spec.name.removesuffix(".job.json") + ".result.json")
    temporary = answer.with_name(answer.name + ".tmp")
    temporary.write_text(json.dumps(info, indent=1))
    temporary.replace(answer)
    return 0


if __name__ == "__main__":
    sys.exit(main())
