"""The results page of a reproduction (``docs/results.md``): our tables beside the paper's.

Every cell reads ``ours (paper)``: success rates in %, ours from this run's ``eval.json``
reports, the paper's from :mod:`services.evaluation.paper` (``–`` where the paper has no such
row). Configurations that did not run say ``skipped``; the page says why, which commands made
every number, and where the videos and joint plots are.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path
from typing import Any, Protocol

from services.evaluation.paper import (
    CONDITION_COLUMN,
    PAPER_TRIALS,
    TITLES,
    paper_overall,
    paper_phases,
)
from services.evaluation.report import TableBlock, ci_cell, paper_table
from services.evaluation.reproduce.manifest import Manifest
from services.evaluation.reproduce.plan import DatasetPlan, ModelPlan, Settings
from services.evaluation.tally import COLUMNS

TASKS = ("two-target", "two-source", "three-ball")
CONDITIONS = ("up", "down")
QUICK_BANNER = (
    "> **This is a `--quick` run**: tiny models trained for a few steps on one demonstration per "
    "condition, a few short trials. It shows that every stage runs and what the page looks "
    "like; its success rates say nothing about the method.\n"
)


class RunOptions(Protocol):
    command: str
    """The command line that started the run."""


class FinishedRun(Protocol):
    """What the page reads of a run (:class:`services.evaluation.reproduce.stages.Reproduction`)."""

    options: RunOptions
    out: Path
    settings: Settings
    manifest: Manifest
    datasets: list[DatasetPlan]
    models: list[ModelPlan]
    siglip_missing: str | None

    def eval_name(self, model: ModelPlan, task: str, swap: bool) -> str: ...


def _paper(value: int | None) -> str:
    return "–" if value is None else str(value)


def _report(run: FinishedRun, name: str) -> dict[str, Any] | None:
    record = run.manifest.stages.get(name, {})
    if record.get("status") != "done":
        return None
    return json.loads((run.out / record["report"]).read_text())


def _block(run: FinishedRun, model: ModelPlan, task: str) -> TableBlock:
    report = _report(run, run.eval_name(model, task, False))
    paper_method = model.paper_method or ""
    rows = []
    for condition in CONDITIONS:
        paper = paper_phases(task, paper_method, condition) or {}
        cells = []
        for column in COLUMNS:
            ours = "skipped"
            if report is not None:
                ours = str(round(100 * report["per_condition"][condition][column]["rate"]))
            cells.append(f"{ours} ({_paper(paper.get(column))})")
        rows.append((condition.capitalize(), cells))
    ours = ci_cell(report["overall"]["overall"]) if report is not None else "skipped"
    method = model.method + (f" [{model.note}]" if model.note else "")
    return TableBlock(method, rows, f"{ours} ({_paper(paper_overall(task, paper_method))})")


def task_table(run: FinishedRun, task: str) -> str:
    """The section of one task: title, how to read it, the table."""
    blocks = [_block(run, m, task) for m in run.models if task in m.tasks]
    return (
        f"## {TITLES[task]}\n\nCells: ours (paper), success rate in %; the overall row "
        f"gives ours with its Wilson 95 % interval. {run.settings.trials} trials per "
        f"condition here, {PAPER_TRIALS} in the paper.\n\n"
        + paper_table(blocks, CONDITION_COLUMN[task])
    )


def _demos(run: FinishedRun, model: ModelPlan) -> str:
    plans = {d.name: d for d in run.datasets}
    used = [plans[d] for d in model.datasets]
    tasks = [t for d in used for t in d.tasks]
    per = used[0].per_condition
    total = 2 * per * len(tasks)
    if len(tasks) == 1:
        return f"{total} ({per} Up, {per} Down)"
    return f"{total} (Two-Target & Two-Source: {per} Up, {per} Down each)"


def _status(run: FinishedRun, model: ModelPlan) -> str:
    record = run.manifest.stages.get(f"train/{model.name}", {})
    if record.get("status") == "done":
        loss = record.get("loss")
        loss_text = f", final loss {loss:.3f}" if isinstance(loss, float) else ""
        return f"trained {record.get('step')} steps{loss_text}, {record.get('wall_s')} s"
    return str(record.get("status", "not run"))


def configurations(run: FinishedRun) -> str:
    """Our version of the paper's Table I (training configurations)."""
    lines = [
        "## Training configurations (the paper's Table I)\n",
        "| Model | Training scope | Language encoder | Demonstrations | Status |",
        "|---|---|---|---|---|",
    ]
    for m in run.models:
        encoder = m.encoder or "None"
        lines.append(
            f"| {m.method} | {m.scope} | {encoder} | {_demos(run, m)} | {_status(run, m)} |"
        )
    return "\n".join(lines) + "\n"


def swap_section(run: FinishedRun) -> str:
    """The instruction-swap results (does the policy go where the words say?)."""
    rows = []
    for model in run.models:
        report = _report(run, run.eval_name(model, "two-target", True))
        if report is None:
            continue
        for condition in report["conditions"]:
            group = report["per_condition"][condition]
            rows.append(
                f"| {model.method} | {condition.capitalize()} | {group['instruction']} | "
                f"{round(100 * group['overall']['rate'])} | "
                f"{round(100 * group['instructed_target']['rate'])} |"
            )
    if not rows:
        return ""
    head = (
        "## Language following: instruction swap (Two-Target)\n\nEach scene is run with the "
        "other condition's instruction. A policy that follows language takes the ball to "
        "the *instructed* target, so its success against the scene's own target drops "
        "and the last column rises.\n\n| Method | Scene | Instruction given | Success at "
        "the scene's target (%) | Ball at the instructed target (%) |\n|---|---|---|---|---|"
    )
    return head + "\n" + "\n".join(rows) + "\n"


def short_reason(reason: str) -> str:
    """A missing-weights message without its how-to part, on one line."""
    return " ".join(reason.split("To get them:")[0].split())


def skipped_section(run: FinishedRun) -> str:
    """Every configuration that did not train, and why."""
    lines = []
    for model in run.models:
        record = run.manifest.stages.get(f"train/{model.name}", {})
        if record.get("status") == "skipped":
            reason = short_reason(str(record.get("reason", "")))
            lines.append(f"- **{model.method}** ({model.name}): skipped: {reason}")
    if run.siglip_missing is not None:
        lines.append("- Bi-VLA Mix used MiniLM in place of SigLIP (no SigLIP weights here).")
    if not lines:
        return ""
    return (
        "## Skipped\n\n" + "\n".join(lines) + "\n\nTo add the missing encoders, get their "
        "weights as services/language/README.md (Weights) says, and rerun the same command: "
        "the finished stages are reused.\n"
    )


def _media_links(folder: Path, page: Path) -> str:
    """`` -> [table](..), [joints](..), [videos](..)`` for the files that exist."""
    names = {"table": "table.md", "joints": "joints.png", "videos": "videos"}
    links = [f"[{label}]({Path(os.path.relpath(folder / name, page.parent))})"
             for label, name in names.items() if (folder / name).exists()]  # fmt: skip
    return " -> " + ", ".join(links) if links else ""


def commands_section(run: FinishedRun, page: Path) -> str:
    """The command behind every stage, with links to the evaluation media."""
    lines = [
        "## How these numbers were made\n",
        f"Whole run: `{run.options.command}` (output folder `{run.out}`, manifest "
        f"`{run.out / 'manifest.json'}`); the stages, each equivalent to the command shown "
        "(`bivla collect` with a router and `bivla robot --clock lockstep` running):\n",
    ]
    for name, record in run.manifest.stages.items():
        command = record.get("command")
        if not command:
            continue
        line = f"- `{name}` ({record.get('wall_s', '?')} s): `{command}`"
        if name.startswith("eval/") and record.get("status") == "done":
            line += _media_links((run.out / record["report"]).parent, page)
        lines.append(line)
    return "\n".join(lines) + "\n"


def render_results(run: FinishedRun, page: Path) -> str:
    """The whole results page."""
    s = run.settings
    wall = run.manifest.data.get("last_run_wall_s", "?")
    limit = f"{s.time_limit:g} s" if s.time_limit else "the task's 20 s"
    intro = (
        "# Results: the paper's experiments in simulation\n\n"
        + (QUICK_BANNER + "\n" if s.quick else "")
        + f"Written {time.strftime('%Y-%m-%d %H:%M')} by `{run.options.command}` on "
        f"{platform.node() or 'this machine'} ({os.cpu_count()} CPUs); this invocation "
        f"took {wall} s (finished stages are reused). Settings: {s.demos} "
        f"demonstration(s) per condition and task (paper: 3; Mix: 1), DABI x10, "
        f"{s.steps} training steps x batch {s.batch_size}, {s.trials} trials per "
        f"condition (paper: {PAPER_TRIALS}), evaluation seeds from 10000, time limit "
        f"{limit}, lockstep clock, judged from simulator state (DESIGN section 4)."
        + (f" Tiny model: {s.to_json()['model']}." if s.model else "")
        + "\n"
    )
    parts = [
        intro,
        configurations(run),
        *(task_table(run, t) for t in TASKS),
        swap_section(run),
        skipped_section(run),
        commands_section(run, page),
    ]
    return "\n".join(p for p in parts if p)


def write_results(path: Path, run: FinishedRun) -> Path:
    """Write the results page to ``path`` (atomically); returns ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(render_results(run, path))
    temporary.replace(path)
    return path
