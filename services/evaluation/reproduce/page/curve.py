"""The demonstrations curve on the results page (``bivla reproduce --curve``): Bi-VLA (MiniLM)
placed on Two-Target against its demonstrations per condition, per training seed, as a table
and a chart (a Mermaid ``xychart-beta`` block, which GitHub draws; text, so the page stays a
function of the records)."""

from __future__ import annotations

import statistics
from typing import Any

from services.evaluation.report import ci_cell
from services.evaluation.reproduce.plan import TWO_TARGET, curve_name
from services.evaluation.reproduce.progress import Progress, Stage

CURVE_TITLE = "## Beyond the paper: success against the number of demonstrations\n"


def curve_stages(progress: Progress) -> dict[int, list[Stage]]:
    """Demonstrations per condition -> the Two-Target evaluations of that point's models (one
    per training seed; the point at ``demos`` is the per-task Bi-VLA (MiniLM) model)."""
    s = progress.settings
    points: dict[int, list[Stage]] = {}
    for demos in s.curve_points():
        data = (TWO_TARGET,) if demos == s.demos else (curve_name(TWO_TARGET, demos),)
        points[demos] = [
            stage
            for stage in progress.stages
            if stage.kind == "eval" and stage.task == TWO_TARGET and not stage.swap
            and stage.model is not None and stage.model.encoder == "minilm"
            and stage.model.datasets == data
        ]  # fmt: skip
    return points


def _report(progress: Progress, stage: Stage) -> dict[str, Any] | None:
    record = progress.record(stage)
    return None if record is None else record.results.get("report")


def _placed(report: dict[str, Any], condition: str) -> str:
    group = report["per_condition"][condition]
    return f"{group['overall']['count']}/{group['n']}"


def curve_section(progress: Progress, command: str) -> str:
    """The section (empty without ``--curve``): one table row per point and training seed,
    each point's median over its seeds, and the chart of the medians of the points done."""
    points = curve_stages(progress)
    if not points:
        return ""
    lines = [
        CURVE_TITLE,
        "Bi-VLA (MiniLM) trained on Two-Target with N demonstrations per condition (each "
        "point's demonstrations hold the smaller points': the same collection seeds), "
        f"evaluated on Two-Target as the tables above. `{command}` runs the points left.\n",
        "| Demonstrations per condition | Training seed | Up placed | Down placed | "
        "Overall, % [95 % interval] |",
        "|---|---|---|---|---|",
    ]
    medians: dict[int, float] = {}
    for demos, stages in points.items():
        rates = []
        for stage in stages:
            report, seed = _report(progress, stage), stage.model.seed  # type: ignore[union-attr]
            if report is None:
                lines.append(f"| {demos} | {seed} | not run | not run | not run |")
                continue
            overall = report["overall"]["overall"]
            rates.append(100 * overall["rate"])
            lines.append(f"| {demos} | {seed} | {_placed(report, 'up')} | "
                         f"{_placed(report, 'down')} | {ci_cell(overall)} |")  # fmt: skip
        if rates:
            medians[demos] = statistics.median(rates)
    return "\n".join([*lines, "", *_chart(medians)]) + "\n"


def _chart(medians: dict[int, float]) -> list[str]:
    """A Mermaid line chart of the median over seeds per point (only points with a run)."""
    if not medians:
        return ["No point of the curve has been run yet.\n"]
    xs = ", ".join(str(demos) for demos in medians)
    ys = ", ".join(f"{rate:.1f}" for rate in medians.values())
    return [
        "Median over training seeds, % placed:\n",
        "```mermaid",
        "xychart-beta",
        '    title "Bi-VLA (MiniLM), Two-Target: placed against demonstrations"',
        f'    x-axis "demonstrations per condition" [{xs}]',
        '    y-axis "placed, % (median over seeds)" 0 --> 100',
        f"    line [{ys}]",
        "```",
    ]
