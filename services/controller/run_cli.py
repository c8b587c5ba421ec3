"""``bivla run``: autonomous episodes with a policy, with per-phase success.

Uses the services already on the network (robot, policy, language) or, with ``--policy DIR``
or when they are missing, starts its own router, language service, policy server and robot
on a private loopback port, and stops them afterwards.
"""

from __future__ import annotations

import argparse
import json
import os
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
    from bivla.deploy.launcher import Launcher
    from bivla.deploy.topology import ServiceSpec

    endpoint = f"tcp/127.0.0.1:{args.port}"
    specs = [ServiceSpec("router", "bivla.cli.main", ("router", "--listen", endpoint))]
    encoder = needs_language(args.policy)
    if encoder:
        specs.append(
            ServiceSpec("language", "services.language", env={"BIVLA_LANGUAGE_ENCODER": encoder})
        )
    specs += [
        ServiceSpec("policy", "services.policy", ("--checkpoint", str(args.policy))),
        ServiceSpec("robot", "services.controller", ("--clock", args.clock)),
    ]
    env = {
        **os.environ,
        "BIVLA_ZENOH_MODE": "client",
        "BIVLA_ZENOH_CONNECT": endpoint,
        "BIVLA_ZENOH_CONNECT_TIMEOUT_MS": "-1",
    }
    return Launcher(specs, env, sys.stderr, lambda name: False), endpoint, bool(encoder)


def _episodes(session, args: argparse.Namespace, language: bool, say) -> list[Any]:
    from bivla.robot_client import RobotClient
    from services.simulator.tasks import make_task

    text = args.instruction or make_task(args.task).instruction(args.condition)
    results = []
    with RobotClient(session) as robot:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            robot.reset(args.task, args.condition, seed)
            if language:
                robot.set_instruction(text)
            result = robot.wait(robot.start("autonomous"), args.timeout)
            result.seed = seed  # type: ignore[attr-defined]
            results.append(result)
            say(f"seed {seed}: {result.outcome} phases {sorted(result.phases)}")
    return results


def run(args: argparse.Namespace) -> int:
    from bivla.bus import BusSettings, open_session
    from bivla.cli.alive import live_tokens
    from bivla.keys import service_of_alive_key

    def say(line: str) -> None:
        if not args.json:
            print(line, file=sys.stderr, flush=True)

    launcher = None
    if args.policy is not None:
        launcher, endpoint, language = _own_services(args)
        launcher.start(launcher.services[0])
    else:
        endpoint, language = "tcp/127.0.0.1:7447", True
    try:
        with open_session(BusSettings(connect=[endpoint], connect_timeout_ms=10_000)) as s:
            up = lambda: {service_of_alive_key(t) for t in live_tokens(s, 1.0)}  # noqa: E731
            if launcher is not None:
                launcher.is_up = lambda name: name in up()
                say("starting router, policy, robot ...")
                launcher.up(300.0)
            elif not {"robot", "policy"} <= up():
                print(
                    "bivla run: no robot and policy on the network; pass --policy DIR to "
                    "start them",
                    file=sys.stderr,
                )
                return 2
            language = language and "language" in up()
            results = _episodes(s, args, language, say)
    finally:
        if launcher is not None:
            launcher.down()
    report = {
        "task": args.task,
        "condition": args.condition,
        "clock": args.clock,
        "policy": str(args.policy) if args.policy else "running services",
        "rates": summary(results),
        "episodes": [
            {
                "seed": r.seed,
                "outcome": r.outcome,
                "phases": r.phases,
                "duration": r.duration,
                "watchdog": r.watchdog,
            }
            for r in results
        ],
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        rates = report["rates"]
        print(
            f"{args.task} {args.condition}: "
            + "  ".join(f"{k} {100 * v:.0f}%" for k, v in rates.items())
            + f"  ({len(results)} episodes)"
        )
    return 0
