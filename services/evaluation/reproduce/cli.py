"""``bivla reproduce``: the paper's whole experiment in simulation. Collects the
demonstrations (3 Up + 3 Down per task, 1 per condition for Mix), trains Bi-ACT, Bi-VLA with
the offline encoder (MiniLM), Bi-VLA (DistilBERT / SigLIP) when their weights are on this
machine, and Bi-VLA Mix, evaluates them on Two-Target, Two-Source and Three-ball, and writes
the results page beside the paper's numbers. Resumable: rerun the same command and finished
stages are reused. Every finished stage writes a small record (settings, command, commit,
input and weights hashes, results, wall time) under --records (default results/reproduce, to
be committed): a rerun on any machine skips the stages recorded, and the page is generated
from the records alone (--report). --status says what is done and left. --quick is the
CI-sized version (tiny models, 1 demo per condition, 2 short trials per condition: a few
minutes; records in OUT/records)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Callable
from pathlib import Path

from bivla.errors import ConfigError
from services.evaluation.reproduce.plan import Settings, quick_settings
from services.evaluation.reproduce.progress import Progress
from services.policy.runtime.names import RUNTIMES
from services.simulator import gl

COMMITTED_RECORDS = Path("results/reproduce")
COMMITTED_PAGE = Path("docs/results.md")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="collect, train and evaluate the paper's configurations",
        description=__doc__,
    )
    p.add_argument("--quick", action="store_true", help="the small CI-sized version")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default runs/reproduce, or runs/reproduce-quick)",
    )
    p.add_argument(
        "--results",
        type=Path,
        default=None,
        help=(
            "results page (default docs/results.md; OUT/results.md with --quick or other --records)"
        ),
    )
    p.add_argument("--fresh", action="store_true", help="ignore the manifest: redo every stage")
    p.add_argument("--demos", type=int, default=None, help="demos per condition (paper: 3)")
    p.add_argument(
        "--trials",
        type=int,
        default=None,
        help="evaluation trials per condition (default 50; the paper: 10)",
    )
    p.add_argument("--steps", type=int, default=None, help="training steps per model")
    p.add_argument(
        "--seeds",
        type=int_list,
        default=None,
        metavar="S,S,...",
        help="training seeds: one model of every configuration per seed (default 0; the "
        "recipe's spread: 0,1,2); seed 0's names have no suffix, others end in -seed-N",
    )
    p.add_argument(
        "--curve",
        type=int_list,
        default=None,
        metavar="N,N,...",
        help="also the demonstrations curve: Bi-VLA (MiniLM) on Two-Target trained on N "
        "demonstrations per condition for each N (with --demos among them), each of --seeds, "
        "e.g. 1,10,30",
    )
    p.add_argument("--batch-size", type=int, default=None)
    p.add_argument("--time-limit", type=float, default=None, help="sim s per trial")
    p.add_argument(
        "--workers", type=int, default=None, help="evaluation worker processes (0: in this process)"
    )
    p.add_argument(
        "--threads", type=int, default=None, help="torch threads per training (default 1)"
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="trainings at once, each in its own process (default 1; 2 with --threads 1 on a "
        "2-core machine: about half the training time)",
    )
    p.add_argument(
        "--runtime",
        choices=RUNTIMES,
        default=None,
        help="the evaluations' inference runtime (default auto; --quick: torch)",
    )
    p.add_argument("--no-swap", action="store_true", help="skip the instruction-swap runs")
    p.add_argument(
        "--records",
        type=Path,
        default=None,
        help="stage records (default results/reproduce; with --quick OUT/records)",
    )
    p.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="STAGE",
        help="run only the stages whose name matches this glob (and what they need); repeatable",
    )
    what = p.add_mutually_exclusive_group()
    what.add_argument(
        "--status", action="store_true", help="print what is done and left; run nothing"
    )
    what.add_argument(
        "--report", action="store_true", help="write the results page from the records; run nothing"
    )
    what.add_argument(
        "--adopt",
        action="append",
        default=[],
        metavar="STAGE=DIR",
        help="record the finished `bivla train` run in DIR as the training STAGE (e.g. "
        "train/bi-vla-minilm-two-source-seed-1=runs/mine), after checking that its recipe, "
        "steps, batch, seed and demonstrations are the stage's; run nothing else; repeatable",
    )
    p.add_argument("--json", action="store_true", help="with --status: JSON on stdout")
    p.set_defaults(func=run)


def int_list(text: str) -> tuple[int, ...]:
    """``0,1,2`` -> ``(0, 1, 2)`` (``--seeds``, ``--curve``).

    Raises:
        argparse.ArgumentTypeError: not comma-separated integers.
    """
    try:
        return tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected comma-separated integers, e.g. 0,1,2"
        ) from None


def settings_from(args: argparse.Namespace) -> Settings:
    """The :class:`Settings` of the command line (``--quick`` first, then each flag given)."""
    flags = ("demos", "trials", "steps", "batch_size", "time_limit", "workers", "threads", "jobs",
             "seeds", "curve", "runtime")  # fmt: skip
    changes = {name: getattr(args, name) for name in flags if getattr(args, name) is not None}
    if args.no_swap:
        changes["swap"] = False
    return quick_settings(**changes) if args.quick else Settings(**changes)


def run(args: argparse.Namespace) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    from bivla.folder_lock import holding
    from services.evaluation.eval_cli import interruptible
    from services.evaluation.reproduce.stages import Options, Reproduction

    interruptible()
    if args.json and not args.status:
        raise ConfigError("--json: only with --status")
    settings = settings_from(args)
    out = args.out or Path("runs/reproduce-quick" if args.quick else "runs/reproduce")
    records = args.records or (out / "records" if args.quick else COMMITTED_RECORDS)
    # the committed page only from the committed records: other records, a page in OUT
    page = COMMITTED_PAGE if records == COMMITTED_RECORDS else out / "results.md"
    results = args.results or page

    def say(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    if args.report:
        from services.evaluation.reproduce.page.results import write_page
        from services.evaluation.reproduce.records import RecordStore

        print(write_page(results, RecordStore(records), settings))
        return 0
    options = Options(out=out, results=results, settings=settings, fresh=args.fresh,
                      command=_command(args), records=records,
                      only=tuple(args.only))  # fmt: skip
    reproduction = Reproduction(options, say)
    if args.status:  # reads only: allowed beside a running reproduction
        return _status(reproduction.ledger.progress, records, args.json)
    with holding(out, "bivla reproduce"):
        if args.adopt:
            return _adopt(reproduction.adopt, args.adopt)
        reproduction.run()
    print(results)
    return 0


def _adopt(adopt: Callable[[str, Path], None], adoptions: list[str]) -> int:
    from services.evaluation.reproduce.adoption import parse_adoption

    for stage, folder in [parse_adoption(text) for text in adoptions]:  # all parsed first
        adopt(stage, folder)
    return 0


def _status(progress: Progress, records: Path, as_json: bool) -> int:
    from services.evaluation.reproduce.status import stage_statuses, status_json, status_text

    lines, jobs = stage_statuses(progress), progress.settings.jobs
    if as_json:
        print(json.dumps(status_json(lines, str(records), jobs), indent=1))
    else:
        print(status_text(lines, str(records), jobs))
    return 0


def _command(args: argparse.Namespace) -> str:
    """The command line of ``args`` (the flags that were given)."""
    words = ["bivla", "reproduce"] + (["--quick"] if args.quick else [])
    for flag in (
        "out",
        "results",
        "demos",
        "trials",
        "steps",
        "batch_size",
        "time_limit",
        "workers",
        "threads",
        "jobs",
        "runtime",
        "records",
    ):
        value = getattr(args, flag)
        if value is not None:
            words += [f"--{flag.replace('_', '-')}", str(value)]
    for flag in ("seeds", "curve"):
        if getattr(args, flag) is not None:
            words += [f"--{flag}", ",".join(str(value) for value in getattr(args, flag))]
    words += (["--no-swap"] if args.no_swap else []) + (["--fresh"] if args.fresh else [])
    for pattern in args.only:
        words += ["--only", pattern]
    return shlex.join(words)
