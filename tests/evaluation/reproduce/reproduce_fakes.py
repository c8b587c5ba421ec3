"""Stand-ins for the collection, training and evaluation of ``bivla reproduce``: they write
what the real ones write (folders, a checkpoint's config and weights, an eval report), in
milliseconds, and count their calls."""

from __future__ import annotations

import contextlib
import json
import os

import pytest

from services.evaluation.report import ReportInputs, build_report
from services.evaluation.reproduce import stages as reproduce_module
from services.evaluation.reproduce.plan import EVAL_SEED
from services.evaluation.trials.results import TrialResult

TRAINED_BY = [{"commit": "f" * 40, "from_step": 0}]
"""The ``code`` entries of every fake training's ``config.json``."""


class Fakes:
    """Stand-ins for the collection, training and evaluation; they count their calls."""

    def __init__(self) -> None:
        self.calls: dict[str, list] = {"collect": [], "train": [], "eval": []}
        self.install = "first"
        """What this machine's packages make of a collection: another value, other bytes."""

    def collect(self, bus, robot, tasks, per_condition, folder, seed, timeout, progress):
        self.calls["collect"].append((tuple(tasks), per_condition, seed))
        (folder / "meta").mkdir(parents=True)
        (folder / "meta" / "info.json").write_text(json.dumps({"install": self.install}))

        class Report:
            kept = [object()] * (2 * per_condition * len(tasks))

            def summary(self) -> str:
                return f"kept {len(self.kept)}"

        return Report()

    def train(self, model, roots, settings, out, resume):
        self.calls["train"].append((model.name, resume))
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps({"code": TRAINED_BY}))
        (out / "model.safetensors").write_bytes(os.urandom(16))  # new weights every time
        return {"step": settings.steps, "loss": 0.25, "command": f"bivla train ... {model.name}"}

    def evaluate(self, config, say=None):
        self.calls["eval"].append((config.policy.name, config.task, config.instruction_swap))
        assert config.seed == EVAL_SEED
        trials = [
            TrialResult(
                c,
                config.seed + i,
                "t",
                "success" if c == "up" else "dropped",
                {"pick": 1.0},
                3.0,
                1.0,
                first_lifted="ball" if c == "up" else "distractor1",
            )
            for c in ("up", "down")
            for i in range(config.trials)
        ]
        report = build_report(
            ReportInputs(
                {"path": str(config.policy), "model_id": "m", "variant": "x", "encoder": None},
                config.task,
                ["up", "down"],
                {"up": "t", "down": "u"},
                config.instruction_swap,
                {"trials_per_condition": config.trials, "seed": config.seed},
                trials,
                len(trials),
                1.0,
            )
        )
        config.out.mkdir(parents=True, exist_ok=True)
        (config.out / "eval.json").write_text(json.dumps(report))
        (config.out / "table.md").write_text("| Method |")
        return report


def install(monkeypatch: pytest.MonkeyPatch, tmp_path) -> Fakes:
    """Put :class:`Fakes` in place of the real stages (and an empty HF cache: no SigLIP, no
    DistilBERT); returns them."""
    import services.evaluation.evaluate as evaluate_module
    import services.evaluation.reproduce.training as training_module
    import services.recorder.collection.collector as collect_module

    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    fakes = Fakes()
    monkeypatch.setattr(
        reproduce_module, "collection_services", lambda log: contextlib.nullcontext(None)
    )
    monkeypatch.setattr(collect_module, "run_collection", fakes.collect)
    monkeypatch.setattr(training_module, "train_model", fakes.train)
    monkeypatch.setattr(evaluate_module, "evaluate", fakes.evaluate)
    return fakes
