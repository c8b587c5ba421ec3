"""Sections of the results page from the records (:mod:`.results`): the plan, what each row is,
the instruction swap and the cost table."""

from __future__ import annotations

import itertools
import shlex
import statistics
from typing import Any

from services.evaluation.paper import TITLES
from services.evaluation.report import first_lifted_summary
from services.evaluation.reproduce.plan import (
    EVAL_SEED,
    THREE_BALL,
    ModelPlan,
    Settings,
    quick_settings,
)
from services.evaluation.reproduce.progress import Progress, Stage
from services.evaluation.reproduce.records import StageRecord
from services.evaluation.reproduce.status import estimate_s, minutes
from services.evaluation.reproduce.training import OFFSETS

ENCODERS = {
    None: "none (no language input)",
    "minilm": "MiniLM (all-MiniLM-L6-v2), the offline stand-in: not the paper's",
    "distilbert": "DistilBERT (distilbert-base-uncased)",
    "siglip": "SigLIP (siglip-base-patch16-224)",
}
FLAGS = (("demos", "--demos"), ("trials", "--trials"), ("steps", "--steps"),
         ("batch_size", "--batch-size"), ("time_limit", "--time-limit"),
         ("threads", "--threads"))  # fmt: skip
"""Settings that change results, or (threads) the page's time estimates."""


def run_flags(settings: Settings) -> list[str]:
    """The ``bivla reproduce`` flags that give ``settings`` (those of :data:`FLAGS`)."""
    base = quick_settings() if settings.quick else Settings()
    flags = ["--quick"] if settings.quick else []
    for name, flag in FLAGS:
        value = getattr(settings, name)
        if value != getattr(base, name):
            flags += [flag, f"{value:g}" if isinstance(value, float) else str(value)]
    if settings.seeds != base.seeds:
        flags += ["--seeds", ",".join(str(seed) for seed in settings.seeds)]
    if settings.curve:
        flags += ["--curve", ",".join(str(n) for n in settings.curve)]
    return flags + (["--no-swap"] if base.swap and not settings.swap else [])


def encoder_label(model: ModelPlan) -> str:
    return ENCODERS.get(model.encoder, str(model.encoder))


def _demos(progress: Progress, model: ModelPlan) -> str:
    """``6 (Two-Target: 3 Up + 3 Down)``: the demonstrations ``model`` trains on."""
    plans = [progress.datasets[d] for d in model.datasets]
    tasks = [t for p in plans for t in p.tasks]
    per = plans[0].per_condition
    where = " & ".join(TITLES[t].split(" (")[0] for t in tasks)
    each = " each" if len(tasks) > 1 else ""
    return f"{2 * per * len(tasks)} ({where}: {per} Up + {per} Down{each})"


def _evaluated(progress: Progress, model: ModelPlan) -> str:
    stages = [s for s in progress.stages if s.kind == "eval" and s.model == model]
    return ", ".join(f"{s.task}{' (swap)' if s.swap else ''}" for s in stages)


def _training(record: StageRecord | None) -> str:
    if record is None:
        return "not run"
    loss = record.results.get("loss")
    loss_text = f", final loss {loss:.3g}" if isinstance(loss, float) else ""
    return f"{record.results.get('step')} steps{loss_text}, {minutes(record.wall_s)}"


def plan_section(progress: Progress, command: str) -> str:
    """The plan as plan.py has it: datasets, Table I, which tasks each model is evaluated on."""
    s, stages = progress.settings, progress.stages
    count = {k: sum(st.kind == k for st in stages) for k in ("collect", "train", "eval")}
    swaps = sum(st.swap for st in stages)
    configs = len({st.model.configuration for st in stages if st.model is not None})
    trainings = f"{configs} training configurations"
    if len(s.seeds) > 1:
        seeds = ", ".join(str(seed) for seed in s.seeds)
        trainings += f" x {len(s.seeds)} training seeds ({seeds}): {count['train']} trainings"
    limit = f"{s.time_limit:g} s" if s.time_limit else "the task's 20 s"
    lines = [
        "## The plan\n",
        f"As `services/evaluation/reproduce/plan.py` has it: {count['collect']} datasets, "
        f"{trainings}, {count['eval']} evaluations "
        f"({swaps} of them the instruction swap). Models trained on one task are evaluated on "
        "that task (Two-Source models also on Three-ball, whose distractor balls they never "
        f"saw); Mix on all three. Settings: DABI x{OFFSETS}, {s.steps} training steps x batch "
        f"{s.batch_size}, {s.trials} trials per condition (the paper: 10), evaluation seeds "
        f"from {EVAL_SEED} (no demonstration was collected on them), time limit {limit}, "
        "lockstep clock, success judged from simulator state."
        + (f" Tiny model: {s.to_json()['model']}." if s.model else "")
        + "\n",
        "| Dataset | Tasks | Demonstrations per condition | First seed |",
        "|---|---|---|---|",
        *(
            f"| `{d.name}` | {', '.join(d.tasks)} | {d.per_condition} | {d.seed} |"
            for d in progress.datasets.values()
        ),
        "",
        "### Training configurations (the paper's Table I)\n",
        "| Model | Training scope | Language encoder | Demonstrations | Evaluated on | Training |",
        "|---|---|---|---|---|---|",
    ]
    for st in (x for x in stages if x.kind == "train" and x.model is not None):
        m = st.model
        lines.append(f"| {m.method} (`{m.name}`) | {m.scope} | {encoder_label(m)} | "  # type: ignore[union-attr]
                     f"{_demos(progress, m)} | {_evaluated(progress, m)} | "  # type: ignore[arg-type]
                     f"{_training(progress.record(st))} |")  # fmt: skip
    lines.append(
        "\nDistilBERT and SigLIP configurations train only where their weights are found "
        "offline (the HF cache or a folder: services/language/README.md); elsewhere they stay "
        "`not run` and the MiniLM rows stand in. Mix uses SigLIP when found, else MiniLM "
        '(then "Bi-VLA (MiniLM-Mix)", compared with the paper\'s SigLIP-Mix row).\n'
    )
    return "\n".join(lines)


def row_line(progress: Progress, stage: Stage, report: dict[str, Any] | None, command: str) -> str:
    """What one table row is: model, data, encoder, trials; its record or how to run it."""
    model = stage.model
    if model is None:
        raise ValueError(f"{stage.name}: an evaluation stage needs its model")
    what = (
        f"- **{model.method}** (`{model.name}`): data `{'`, `'.join(model.datasets)}`, "
        f"demonstrations {_demos(progress, model)}, language encoder {encoder_label(model)}"
    )
    if report is None:
        return f"{what}; not run: `{command} --only {stage.name}`"
    record = progress.record(stage)
    commit = record.code_commit[:12] if record else "unknown"
    return (
        f"{what}; {report['overall']['n']} trials, overall "
        f"{round(100 * report['overall']['overall']['rate'])} % "
        f"[{', '.join(str(round(100 * x)) for x in report['overall']['overall']['ci95'])}]; "
        f"record `{progress.records.path(stage.name)}` (code {commit})"
        + (_lifted(report) if stage.task == THREE_BALL else "")
    )


def seeds_lines(progress: Progress, stages: list[Stage]) -> list[str]:
    """Across training seeds, per configuration of ``stages`` (one task's evaluations): each
    seed's overall rate, and the median and worst of those run (the recipe's spread)."""
    groups: dict[str, list[tuple[int, float | None]]] = {}
    for stage in stages:
        if stage.model is None:
            raise ValueError(f"{stage.name}: an evaluation stage needs its model")
        record = progress.record(stage)
        report = None if record is None else record.results.get("report")
        rate = None if report is None else 100 * report["overall"]["overall"]["rate"]
        groups.setdefault(stage.model.configuration, []).append((stage.model.seed, rate))
    lines = ["Across training seeds (overall, %):\n"]
    for config, runs in groups.items():
        done = [rate for _, rate in runs if rate is not None]
        each = " / ".join("not run" if rate is None else str(round(rate)) for _, rate in runs)
        spread = ""
        if done:
            spread = (f"; median {round(statistics.median(done))}, worst {round(min(done))} "
                      f"(of {len(done)} run)")  # fmt: skip
        lines.append(f"- `{config}`, seeds {'/'.join(str(seed) for seed, _ in runs)}: "
                     f"{each}{spread}")  # fmt: skip
    return lines


def _lifted(report: dict[str, Any]) -> str:
    summary = first_lifted_summary(report)  # which ball the policy went for
    return f"; first ball lifted: {summary}" if summary else ""


def swap_section(progress: Progress, command: str) -> str:
    """The instruction swap on Two-Target: does the policy go where the words say?"""
    stages = [s for s in progress.stages if s.swap]
    if not stages:
        return ""
    lines = [
        "## Language following: instruction swap (Two-Target)\n",
        "Each scene is run with the other condition's instruction. A policy that follows "
        "language takes the ball to the *instructed* target: success at the scene's own "
        "target drops and the last column rises. The paper has no such table.\n",
        "| Method | Scene | Instruction given | Success at the scene's target (%) | Ball at "
        "the instructed target (%) |",
        "|---|---|---|---|---|",
    ]
    left = []
    for stage in stages:
        record = progress.record(stage)
        report = None if record is None else record.results.get("report")
        if report is None:
            left.append(f"- {stage.model.method}: not run: `{command} --only {stage.name}`")  # type: ignore[union-attr]
            continue
        for condition in report["conditions"]:
            group = report["per_condition"][condition]
            lines.append(
                f"| {stage.model.method} | {condition.capitalize()} | {group['instruction']} | "  # type: ignore[union-attr]
                f"{round(100 * group['overall']['rate'])} (n={group['n']}) | "
                f"{round(100 * group['instructed_target']['rate'])} |"
            )
    return "\n".join(lines) + "\n" + ("\n" + "\n".join(left) + "\n" if left else "")


def _machine(record: StageRecord) -> str:
    m = record.machine
    return f"{m.get('cpu_count')} CPUs, {m.get('torch_device')}, {m.get('threads')} thread(s)"


def cost_section(progress: Progress) -> str:
    """Measured wall time of every stage done; the estimate of every stage left."""
    records = list(progress.records.all().values())
    lines = [
        "## Cost\n",
        "Wall time per stage: measured (from its record) where done, estimated where not "
        "(`bivla reproduce --status` gives the same estimates).\n",
        "| Stage | Wall time | Machine | Code commit | Finished |",
        "|---|---|---|---|---|",
    ]
    measured = left = 0.0
    for stage in progress.stages:
        record = progress.record(stage)
        if record is not None:
            measured += record.wall_s
            lines.append(f"| `{stage.name}` | {minutes(record.wall_s)} | {_machine(record)} | "
                         f"{record.code_commit[:12]} | {record.finished_at} |")  # fmt: skip
            continue
        estimate, basis = estimate_s(stage, progress, records)
        left += estimate
        lines.append(f"| `{stage.name}` | not run: ~{minutes(estimate)} ({basis}) | | | |")
    lines.append(f"\nMeasured: {minutes(measured)}; left: ~{minutes(left)} (estimated).\n")
    return "\n".join(lines)


def portable_command(record: StageRecord) -> str:
    """``record.command`` with the run's output folder (its ``run_command``'s ``--out``) as
    ``OUT``, so the page names no folder of the machine that ran it."""
    try:
        words = shlex.split(record.run_command)
    except ValueError:
        return record.command
    out = next((b for a, b in itertools.pairwise(words) if a == "--out"), None)
    if out is None:
        out = "runs/reproduce"  # the default of --out
    return record.command.replace(out.rstrip("/") + "/", "OUT/")


def commands_section(progress: Progress, command: str) -> str:
    """The command behind every stage done (as its record has it)."""
    lines = [
        "## How these numbers were made\n",
        f"Whole run: `{command}`. Each stage done ran the equivalent of (`bivla collect` with a "
        "router and `bivla robot --clock lockstep` running; `OUT`: the run's output folder, "
        "`--out`):\n",
    ]
    done = [(s, r) for s in progress.stages if (r := progress.record(s)) is not None]
    lines += [f"- `{stage.name}`: `{portable_command(record)}`" for stage, record in done]
    if not done:
        lines.append("- none yet")
    return "\n".join(lines) + "\n"
