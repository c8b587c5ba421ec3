"""The results page (``docs/results.md``) from the stage records alone: no weights, no data.

``bivla reproduce --report`` writes it, and so does every ``bivla reproduce`` at its end; the
same records and settings always give the same page (nothing of the machine that renders it
goes in), which a test checks against the committed page. Sections: where the run stands, the
plan as :mod:`.plan` has it (the paper's Table I), one table per task whose cells read ``ours
(paper)`` with the number of trials and Wilson 95 % intervals, what each row is, the
instruction swap, the demonstrations curve (with ``--curve``), and the measured cost per
stage. A row not yet run reads ``not run`` with the command that runs it.
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Any

from services.evaluation.paper import (
    CONDITION_COLUMN,
    PAPER_TRIALS,
    TITLES,
    paper_overall,
    paper_phases,
)
from services.evaluation.report import TableBlock, ci_cell, paper_table
from services.evaluation.reproduce.page.curve import curve_section
from services.evaluation.reproduce.page.parts import (
    commands_section,
    cost_section,
    plan_section,
    row_line,
    run_flags,
    seeds_lines,
    swap_section,
)
from services.evaluation.reproduce.plan import (
    THREE_BALL,
    TWO_SOURCE,
    TWO_TARGET,
    Settings,
    datasets,
    models,
)
from services.evaluation.reproduce.progress import Progress, Stage
from services.evaluation.reproduce.records import RecordStore
from services.evaluation.reproduce.training import recipe
from services.evaluation.tally import COLUMNS

TASKS = (TWO_TARGET, TWO_SOURCE, THREE_BALL)
CONDITIONS = ("up", "down")
PARTIAL_PAGE = "experiments/2026-12-14-partial-results.md"
QUICK_BANNER = (
    "> **This is a `--quick` run**: tiny models trained for a few steps on one demonstration "
    "per condition, a few short trials. It shows that every stage runs and what the page "
    "looks like; its success rates say nothing about the method.\n"
)


def page_progress(records: RecordStore, settings: Settings) -> Progress:
    """The plan's progress as the records alone tell it: every output counts as present and
    nothing as blocked (the page does not depend on the machine); SigLIP's Mix row is planned
    when a SigLIP training is recorded."""
    siglip = any("siglip" in name for name in records.all() if name.startswith("train/"))
    return Progress(records, settings, datasets(settings), models(settings, siglip=siglip),
                    present=lambda stage, sha256: True,
                    recipe=lambda model: recipe(model, settings))  # fmt: skip


def _paper(value: int | None) -> str:
    return "–" if value is None else str(value)


def _report(progress: Progress, stage: Stage | None) -> dict[str, Any] | None:
    record = None if stage is None else progress.record(stage)
    return None if record is None else record.results.get("report")


def _block(progress: Progress, stage: Stage) -> TableBlock:
    model, task = stage.model, str(stage.task)
    if model is None:
        raise ValueError(f"{stage.name}: an evaluation stage needs its model")
    report, paper_method = _report(progress, stage), model.paper_method or ""
    rows = []
    for condition in CONDITIONS:
        paper = paper_phases(task, paper_method, condition) or {}
        cells = []
        for column in COLUMNS:
            ours = "not run"
            if report is not None:
                ours = str(round(100 * report["per_condition"][condition][column]["rate"]))
            cells.append(f"{ours} ({_paper(paper.get(column))})")
        rows.append((condition.capitalize(), cells))
    ours = ci_cell(report["overall"]["overall"]) if report is not None else "not run"
    seeded = len(progress.settings.seeds) > 1
    method = model.method + (f", seed {model.seed}" if seeded else "")
    method += f" [{model.note}]" if model.note else ""
    return TableBlock(method, rows, f"{ours} ({_paper(paper_overall(task, paper_method))})")


def task_section(progress: Progress, task: str, command: str) -> str:
    """One task's table beside the paper's, and what each of its rows is."""
    stages = [
        s
        for s in progress.stages
        if s.kind == "eval" and s.task == task and not s.swap and s.model and s.model.curve is None
    ]
    trials = progress.settings.trials
    lines = [
        f"## {TITLES[task]}\n",
        f"Cells: ours (paper), success rate in %; the overall row: ours with its Wilson 95 % "
        f"interval (the paper's). Ours: {trials} trial(s) per condition ({2 * trials} per row) "
        f"in simulation; the paper: {PAPER_TRIALS} per condition on the real robot.\n",
        paper_table([_block(progress, s) for s in stages], CONDITION_COLUMN[task]),
        "Rows:\n",
    ]
    for stage in stages:
        lines.append(row_line(progress, stage, _report(progress, stage), command))
    if len(progress.settings.seeds) > 1:
        lines += ["", *seeds_lines(progress, stages)]
    return "\n".join(lines) + "\n"


def render_page(records: RecordStore, settings: Settings) -> str:
    """The whole page (see the module docstring).

    Raises:
        services.evaluation.reproduce.records.RecordError: a record is invalid (naming its file).
    """
    progress = page_progress(records, settings)
    command = shlex.join(["bivla", "reproduce", *run_flags(settings)])
    if str(records.root) != "results/reproduce":
        command += f" --records {shlex.quote(str(records.root))}"
    parts = [
        _intro(progress, settings, command, records),
        plan_section(progress, command),
        *(task_section(progress, t, command) for t in TASKS),
        swap_section(progress, command),
        curve_section(progress, command),
        cost_section(progress),
        commands_section(progress, command),
    ]
    return "\n".join(p for p in parts if p)


def _intro(progress: Progress, settings: Settings, command: str, records: RecordStore) -> str:
    done = [s for s in progress.stages if progress.record(s) is not None]
    total = len(progress.stages)
    head = "# Results: the paper's experiments in simulation\n\n"
    head += QUICK_BANNER + "\n" if settings.quick else ""
    head += (
        f"Generated from the stage records in `{records.root}` alone (`{command} --report`); "
        "a test fails when this page and a regeneration differ, so edit the code, not the "
        "page.\n\n"
    )
    if not done:
        head += (
            f"**Nothing of the full run is done yet** (0 of {total} stages recorded). Every "
            "table below reads `not run` and gives the command that runs each row; "
            f"`{command}` runs them all and resumes from the records, across sessions and "
            f"machines; `{command} --status` says what is left and how long it takes.\n"
        )
    else:
        head += (
            f"**{len(done)} of {total} stages done** (recorded). `{command}` runs the rest "
            f"(`--status`: what is left, with time estimates).\n"
        )
    if not settings.quick:
        head += (
            f"\nMeasurements made before these records (partial: one Mix-like model, 20 "
            f"trials, 2026-12-14 to 12-17): [{PARTIAL_PAGE}]({PARTIAL_PAGE}).\n"
        )
    return head


def write_page(path: Path, records: RecordStore, settings: Settings) -> Path:
    """Write the page to ``path`` (atomically); returns ``path``."""
    text = render_page(records, settings)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    temporary.replace(path)
    return path
