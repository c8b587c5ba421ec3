"""``bivla run``: autonomous episodes with a policy, with per-phase success.

Uses the services already on the network (robot, policy, language) or, with ``--policy DIR``
or when they are missing, starts its own router, language service, policy server and robot
on a private loopback port, and stops them afterwards.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

PHASES = ("pick", "move", "place")


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "run",
        help="run autonomous episodes and print per-phase success",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--task", required=True, help="two-target, two-source or three-ball")
    parser.add_argument("--condition", required=True, help="up or down")
    parser.add_argument("--seeds", type=int, default=1, help="episodes (seeds first-seed..)")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--policy", type=Path, help="checkpoint folder: start our own services")
    parser.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--instruction", help="instruction text (default: the task's own)")
    parser.add_argument("--port", type=int, default=27900, help="private router port")
    parser.add_argument("--timeout", type=float, default=300.0, help="wall s per episode")
    parser.add_argument(
        "--time-limit", type=float, help="sim s per episode (default: the task's, 20)"
    )
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run)


def needs_language(checkpoint: Path) -> str | None:
    """The checkpoint's text encoder (``None`` for Bi-ACT or replay)."""
    config = checkpoint / "config.json"
    if not config.is_file():
        return None
    return json.loads(config.read_text()).get("model", {}).get("encoder")


def summary(results: list[Any]) -> dict[str, Any]:
    """Per-phase success rates (share of episodes that reached each phase) and overall."""
    n = max(1, len(results))
    rates = {p: sum(p in r.phases for r in results) / n for p in PHASES}
    rates["overall"] = sum(r.outcome == "success" for r in results) / n
    return rates


def _own_services(args: argparse.Namespace):
    """A launcher of the topology's router, policy, robot (and language, when the checkpoint
    needs an encoder), on the private port."""
    from bivla.deploy.local import LocalSystem, local_launcher

    encoder = needs_language(args.policy)
    only = {"router", "policy", "robot"} | ({"language"} if encoder else set())
    system = LocalSystem(
        checkpoint=str(args.policy), data="data", clock=args.clock,
        encoder=encoder or "minilm", port=args.port, gateway_port=0,
    )  # fmt: skip
    launcher, endpoint = local_launcher(system, out=sys.stderr, only=only)
    return launcher, endpoint, bool(encoder)


def _episodes(session, args: argparse.Namespace, language: bool, say) -> list[Any]:
    from bivla.robot_client import RobotClient
    from services.simulator.tasks import make_task

    text = args.instruction or make_task(args.task).instruction(args.condition)
    results = []
    with RobotClient(session) as robot:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            # an episode that ended in fault (its outcome says so) must not stop the others
            robot.reset(
                args.task, args.condition, seed, clear_fault=True, time_limit=args.time_limit
            )
            if language:
                robot.set_instruction(text)
            result = robot.wait(robot.start("autonomous"), args.timeout)
            result.seed = seed  # type: ignore[attr-defined]
            results.append(result)
            done = f"[{len(results)}/{args.seeds}]"
            say(f"{done} seed {seed}: {progress_line(result)}")
    return results


def progress_line(result: Any) -> str:
    """One episode for the progress log: outcome (with the robot's reason, if it gave one),
    phases reached, where the ball ended."""
    outcome = f"{result.outcome} ({result.reason})" if result.reason else str(result.outcome)
    where = _ball(result.detail).get("ball_in")
    ball = "" if where is None else f", ball in {','.join(where) or 'no target'}"
    return f"{outcome} phases {sorted(result.phases)}{ball}"


def run(args: argparse.Namespace) -> int:
    from bivla.bus import BusSettings, live_services, open_session
    from bivla.deploy.launcher import running

    def say(line: str) -> None:  # progress on stderr, also with --json (that goes to stdout)
        print(line, file=sys.stderr, flush=True)

    if args.policy is not None:
        launcher, endpoint, language = _own_services(args)
        say("starting router, policy, robot ...")
        with running(launcher, endpoint, 300.0) as session:
            results = _episodes(session, args, language, say)
    else:
        with open_session(BusSettings()) as session:
            up = live_services(session)
            if not {"robot", "policy"} <= up:
                print("bivla run: no robot and policy on the network; pass --policy DIR to "
                      "start them", file=sys.stderr)  # fmt: skip
                return 2
            results = _episodes(session, args, "language" in up, say)
    _report(args, results)
    return 0


CHUNK_FIGURES = ("chunks", "chunk_rtt_median_ms", "chunk_rtt_p99_ms", "watchdog_holds",
                 "failed_requests")  # fmt: skip


def _chunk_figures(detail: dict[str, Any]) -> dict[str, Any]:
    """The robot's per-episode chunk figures (round trip in wall ms, holds)."""
    return {k: detail[k] for k in CHUNK_FIGURES if k in detail}


def chunk_summary(results: list[Any]) -> dict[str, Any]:
    """Over episodes: chunks, median of the per-episode median round trips, worst p99, holds."""
    import numpy as np

    figures = [_chunk_figures(r.detail) for r in results]
    medians = [f["chunk_rtt_median_ms"] for f in figures if "chunk_rtt_median_ms" in f]
    p99s = [f["chunk_rtt_p99_ms"] for f in figures if "chunk_rtt_p99_ms" in f]
    return {
        "chunks": sum(f.get("chunks", 0) for f in figures),
        "rtt_median_of_medians_ms": float(np.median(medians)) if medians else None,
        "rtt_worst_p99_ms": max(p99s) if p99s else None,
        "watchdog_holds": sum(f.get("watchdog_holds", 0) for f in figures),
    }


def _ball(detail: dict[str, Any]) -> dict[str, Any]:
    """Where the episode left the ball: ``final_ball_xy`` (m) and ``ball_in`` (the conditions
    whose target holds it; empty when none); and ``first_lifted``, the first ball lifted
    (``None``: none), where the robot reports it."""
    if "ball_x" not in detail:  # a robot from before these figures
        return {}
    names = str(detail.get("ball_in", ""))
    figures = {"final_ball_xy": [detail["ball_x"], detail["ball_y"]],
               "ball_in": names.split(",") if names else []}  # fmt: skip
    if "first_lifted" in detail:
        figures["first_lifted"] = str(detail["first_lifted"]) or None
    return figures


def ball_tally(episodes: list[dict[str, Any]]) -> dict[str, int]:
    """Episodes per target the ball ended in (``none``: in no target; ``unknown``: no
    figure)."""
    keys = [None if e.get("ball_in") is None else ",".join(e["ball_in"]) for e in episodes]
    return _count(keys)


def lift_tally(episodes: list[dict[str, Any]]) -> dict[str, int]:
    """Episodes per first ball lifted (``none``: none lifted; ``unknown``: not reported)."""
    return _count([e["first_lifted"] or "" if "first_lifted" in e else None for e in episodes])


def _count(keys: list[str | None]) -> dict[str, int]:
    tally: dict[str, int] = {}
    for key in keys:
        name = "unknown" if key is None else key or "none"
        tally[name] = tally.get(name, 0) + 1
    return dict(sorted(tally.items()))


def _report(args: argparse.Namespace, results: list[Any]) -> None:
    episodes = [
        {"seed": r.seed, "outcome": r.outcome, "reason": r.reason, "phases": r.phases,
         "duration": r.duration, "watchdog": r.watchdog, "chunks": _chunk_figures(r.detail),
         **_ball(r.detail)}
        for r in results
    ]  # fmt: skip
    report = {"task": args.task, "condition": args.condition, "clock": args.clock,
              "policy": str(args.policy) if args.policy else "running services",
              "rates": summary(results), "chunks": chunk_summary(results),
              "ball_in": ball_tally(episodes), "first_lifted": lift_tally(episodes),
              "episodes": episodes}  # fmt: skip
    if args.json:
        print(json.dumps(report, indent=2))
        return
    rates = "  ".join(f"{k} {100 * v:.0f}%" for k, v in report["rates"].items())
    print(f"{args.task} {args.condition}: {rates}  ({len(results)} episodes)")
    print("  ball ended in: " + ", ".join(f"{k} {v}" for k, v in report["ball_in"].items()))
    print(
        "  first ball lifted: " + ", ".join(f"{k} {v}" for k, v in report["first_lifted"].items())
    )
    c = report["chunks"]
    if c["chunks"]:
        print(f"  chunks {c['chunks']}, round trip median {c['rtt_median_of_medians_ms']:.1f} ms "
              f"(worst episode p99 {c['rtt_worst_p99_ms']:.1f} ms), watchdog holds "
              f"{c['watchdog_holds']}")  # fmt: skip
