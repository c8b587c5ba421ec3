"""The evaluation report: JSON schema ``bivla-eval/1`` and markdown tables in the paper's format.

The JSON (written by ``bivla eval --json``) is stable; :func:`check_report` verifies a document
against it. Keys:

* ``schema``: ``"bivla-eval/1"``; ``task``; ``conditions`` (in order); ``instruction_swap``.
* ``policy``: ``{"path", "model_id", "variant", "encoder"}``.
* ``settings``: ``{"trials_per_condition", "seed", "workers", "time_limit_s", "clock", "device",
  "videos_per_condition", "executor"}``; ``executor``: the robot's chunk-executor settings in
  force (``requery_s``, ``ensemble``, ``ensemble_m``, ``latency_factor``).
* ``per_condition``: condition -> ``{"n", "instruction", "pick", "move", "place", "overall",
  "instructed_target", "outcomes"}``; each rate is ``{"rate", "ci95": [lo, hi], "count"}``
  (fractions, Wilson 95 %). ``instructed_target``: the ball ended in the target of the
  condition whose instruction was given (with ``instruction_swap``: the other one).
* ``overall``: the same over every trial (no ``instruction``).
* ``aggregated``: LeRobot ``eval_info.json`` style: ``pc_success`` (%), ``eval_s``,
  ``eval_ep_s`` (wall s), ``n_episodes``.
* ``trials``: one per trial: ``condition, seed, instruction, instructed_condition, outcome,
  phases {phase: s}, duration_s, wall_s, watchdog, fault, policy_errors, final_ball_xy,
  in_target_of, video`` and ``first_lifted`` (the first ball lifted clear of the table, or
  null; absent from reports made before it existed).
* ``per_condition`` also holds ``first_lifted``: ball name (or ``"none"``) -> trials.
* ``videos``, ``plots``: files written (paths as given); ``complete``: every planned trial ran;
  ``failures``: failed workers (``worker, returncode, stderr_tail, unfinished``);
  ``wall_time_s``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

from bivla.errors import BivlaError
from services.evaluation.tally import COLUMNS, Rate, Tally, tally, tally_by_condition
from services.evaluation.trials.results import TrialResult

SCHEMA: Final = "bivla-eval/1"
TOP_KEYS: Final = (
    "schema",
    "policy",
    "task",
    "conditions",
    "instruction_swap",
    "settings",
    "per_condition",
    "overall",
    "aggregated",
    "trials",
    "videos",
    "plots",
    "complete",
    "failures",
    "wall_time_s",
)
TRIAL_KEYS: Final = (
    "condition",
    "seed",
    "instruction",
    "instructed_condition",
    "outcome",
    "phases",
    "duration_s",
    "wall_s",
    "watchdog",
    "fault",
    "policy_errors",
    "final_ball_xy",
    "in_target_of",
    "video",
)
OPTIONAL_TRIAL_KEYS: Final = ("first_lifted",)
"""Trial keys a report has from later versions on (not required by :func:`check_report`)."""
RATE_KEYS: Final = ("rate", "ci95", "count")


class ReportSchemaError(BivlaError):
    """A document is not a valid ``bivla-eval/1`` report."""


@dataclass
class ReportInputs:
    """Everything a report is made of (see the module docstring for the meaning)."""

    policy: dict[str, Any]
    task: str
    conditions: list[str]
    instructions: dict[str, str]
    instruction_swap: bool
    settings: dict[str, Any]
    results: list[TrialResult]
    planned: int
    wall_time_s: float
    failures: list[dict[str, Any]] = field(default_factory=list)
    videos: list[str] = field(default_factory=list)
    plots: list[str] = field(default_factory=list)


def instructed_condition(result: TrialResult, instructions: Mapping[str, str]) -> str | None:
    """The condition whose instruction ``result`` was given (``instructions``: condition ->
    text); ``None`` for a text of no condition."""
    return next((c for c, text in instructions.items() if text == result.instruction), None)


def _followed(results: Iterable[TrialResult], instructions: Mapping[str, str]) -> Rate:
    group = list(results)
    count = sum(instructed_condition(r, instructions) in r.in_target_of for r in group)
    return Rate(count, len(group))


def _group(t: Tally, results: list[TrialResult], inputs: ReportInputs) -> dict[str, Any]:
    data = t.to_json()
    data["instructed_target"] = _followed(results, inputs.instructions).to_json()
    return data


def _per_condition(results: list[TrialResult], inputs: ReportInputs) -> dict[str, Any]:
    groups = {}
    for condition, group_tally in tally_by_condition(results, inputs.conditions).items():
        group = [r for r in results if r.condition == condition]
        given = _other(condition, inputs) if inputs.instruction_swap else condition
        groups[condition] = {"instruction": inputs.instructions.get(given, ""),
                             **_group(group_tally, group, inputs),
                             "first_lifted": first_lifted_counts(group)}  # fmt: skip
    return groups


def first_lifted_counts(results: Iterable[TrialResult]) -> dict[str, int]:
    """Ball name (``"none"``: no ball lifted) -> how many of ``results`` lifted it first."""
    counts: dict[str, int] = {}
    for result in results:
        name = result.first_lifted or "none"
        counts[name] = counts.get(name, 0) + 1
    return dict(sorted(counts.items()))


def _trial_rows(results: list[TrialResult], inputs: ReportInputs) -> list[dict[str, Any]]:
    rows = []
    for result in results:
        row = result.to_json()
        row["instructed_condition"] = instructed_condition(result, inputs.instructions)
        rows.append({key: row.get(key) for key in (*TRIAL_KEYS, *OPTIONAL_TRIAL_KEYS)})
    return rows


def build_report(inputs: ReportInputs) -> dict[str, Any]:
    """The ``bivla-eval/1`` document of an evaluation (trials sorted by condition, seed)."""
    order = {c: i for i, c in enumerate(inputs.conditions)}
    results = sorted(inputs.results, key=lambda r: (order.get(r.condition, 99), r.seed))
    overall, n, wall = _group(tally(results), results, inputs), len(results), inputs.wall_time_s
    return {
        "schema": SCHEMA, "policy": inputs.policy, "task": inputs.task,
        "conditions": list(inputs.conditions), "instruction_swap": inputs.instruction_swap,
        "settings": inputs.settings, "per_condition": _per_condition(results, inputs),
        "overall": overall,
        "aggregated": {"pc_success": round(100 * overall["overall"]["rate"], 2),
                       "eval_s": round(wall, 3), "eval_ep_s": round(wall / n, 3) if n else 0.0,
                       "n_episodes": n},
        "trials": _trial_rows(results, inputs), "videos": list(inputs.videos),
        "plots": list(inputs.plots), "complete": n == inputs.planned and not inputs.failures,
        "failures": list(inputs.failures), "wall_time_s": round(wall, 3),
    }  # fmt: skip


def _other(condition: str, inputs: ReportInputs) -> str:
    others = [c for c in inputs.conditions if c != condition]
    return others[0] if others else condition


def _check_rate(value: Any, where: str) -> None:
    if not isinstance(value, dict) or any(k not in value for k in RATE_KEYS):
        raise ReportSchemaError(f"{where}: expected {{rate, ci95, count}}, got {value!r}")
    lo, hi = value["ci95"]
    if not 0.0 <= lo <= value["rate"] <= hi <= 1.0:
        raise ReportSchemaError(f"{where}: rate {value['rate']} outside its ci95 [{lo}, {hi}]")


def _check_group(group: Any, where: str) -> None:
    if not isinstance(group, dict) or not isinstance(group.get("n"), int):
        raise ReportSchemaError(f"{where}: expected a group with an integer n")
    for column in (*COLUMNS, "instructed_target"):
        _check_rate(group.get(column), f"{where}.{column}")


def check_report(data: Any) -> None:
    """Verify that ``data`` is a ``bivla-eval/1`` report.

    Raises:
        ReportSchemaError: naming the first key that is missing or wrong.
    """
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        raise ReportSchemaError(
            f"not a {SCHEMA} report (schema {data.get('schema')!r})"
            if isinstance(data, dict)
            else "not a JSON object"
        )
    missing = [k for k in TOP_KEYS if k not in data]
    if missing:
        raise ReportSchemaError(f"report lacks {missing}")
    if set(data["per_condition"]) != set(data["conditions"]):
        raise ReportSchemaError("per_condition does not match conditions")
    for condition, group in data["per_condition"].items():
        _check_group(group, f"per_condition.{condition}")
    _check_group(data["overall"], "overall")
    for number, trial in enumerate(data["trials"]):
        lost = [k for k in TRIAL_KEYS if k not in trial]
        if lost:
            raise ReportSchemaError(f"trials[{number}] lacks {lost}")
    if data["overall"]["n"] != len(data["trials"]):
        raise ReportSchemaError("overall.n is not the number of trials")


# -- markdown in the paper's format ------------------------------------------------------


@dataclass
class TableBlock:
    """One method of a paper-style table: a row of four cells per condition and the overall
    cell (printed under the Overall column, underlined in the paper, bold here)."""

    method: str
    rows: list[tuple[str, list[str]]]
    overall: str


def paper_table(blocks: Sequence[TableBlock], condition_column: str) -> str:
    """``| Method | Target | Pick | Move | Place | Overall |`` with the paper's layout."""
    lines = [
        f"| Method | {condition_column} | Pick | Move | Place | Overall |",
        "|---|---|---|---|---|---|",
    ]
    for block in blocks:
        for number, (condition, cells) in enumerate(block.rows):
            method = block.method if number == 0 else ""
            lines.append(f"| {method} | {condition} | " + " | ".join(cells) + " |")
        lines.append(f"|  |  |  |  |  | **{block.overall}** |")
    return "\n".join(lines) + "\n"


def percent_cell(rate: Mapping[str, Any], n: int) -> str:
    """``80 (8/10)``: a rate of the report in whole percent with its count."""
    return f"{round(100 * rate['rate'])} ({rate['count']}/{n})"


def ci_cell(rate: Mapping[str, Any]) -> str:
    """``50 [30, 70]``: a rate in whole percent with its Wilson 95 % interval."""
    lo, hi = rate["ci95"]
    return f"{round(100 * rate['rate'])} [{round(100 * lo)}, {round(100 * hi)}]"


def report_block(report: Mapping[str, Any], method: str) -> TableBlock:
    """The table block of one report: percent (count) per phase, overall with its CI."""
    rows = []
    for condition in report["conditions"]:
        group = report["per_condition"][condition]
        rows.append((condition.capitalize(), [percent_cell(group[c], group["n"]) for c in COLUMNS]))
    return TableBlock(method, rows, ci_cell(report["overall"]["overall"]))


def report_markdown(report: Mapping[str, Any], method: str | None = None) -> str:
    """The report as a paper-style table, with a line saying what was run."""
    from services.evaluation.paper import CONDITION_COLUMN, TITLES

    task = report["task"]
    label = method or str(report["policy"].get("model_id") or report["policy"]["path"])
    swap = " (instruction swap)" if report["instruction_swap"] else ""
    settings = report["settings"]
    head = (
        f"### {TITLES.get(task, task)}{swap}\n\n{report['overall']['n']} trials "
        f"({settings['trials_per_condition']} per condition, seeds from "
        f"{settings['seed']}); success rates in %, (count/n); overall with its "
        f"Wilson 95 % interval.\n\n"
    )
    table = paper_table([report_block(report, label)], CONDITION_COLUMN.get(task, "Case"))
    return head + table + _lifted_line(report)


def _lifted_line(report: Mapping[str, Any]) -> str:
    summary = first_lifted_summary(report)
    return f"\nFirst ball lifted: {summary}\n" if summary else ""


def first_lifted_summary(report: Mapping[str, Any]) -> str:
    """``up: ball 45, distractor1 3, none 2; down: ...`` from a report's per-condition
    ``first_lifted`` counts, in the report's condition order (``""`` for a report made before
    ``first_lifted`` existed)."""
    parts = []
    for condition in report["conditions"]:
        counts = report["per_condition"][condition].get("first_lifted")
        if counts:
            parts.append(f"{condition}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    return "; ".join(parts)
