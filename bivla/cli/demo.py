"""``bivla demo``: the whole system, then two instructions over HTTP, as ``make demo`` runs it.

Starts every service (``bivla up``'s topology, lockstep clock so a slow machine does not change
the outcome), posts "put ball downward" then "put ball upward" to the gateway as Two-Target
autonomous episodes (on two scenes it is known to succeed on, see :data:`INSTRUCTIONS`),
follows the gateway's event stream, prints each phase and the outcome,
and says where the web page, the recordings and the topics are. Exit 0 only if both episodes
ran to an outcome (success or not).
"""

from __future__ import annotations

import argparse
import json
import os
import time
import urllib.request
from pathlib import Path

from bivla.cli.up import add_up_arguments, launcher_for

INSTRUCTIONS = (("put ball downward", "down", 100), ("put ball upward", "up", 104))
"""(instruction, Two-Target condition, scene seed). The seeds are scenes the shipped checkpoint
succeeds on in ``bivla run`` (lockstep; the weights it was fine-tuned from did too): the
demo shows the system working end to end. How often it works is what ``bivla eval`` measures
(Two-Target Up 90 %, Down 95 % in ``bivla run`` over seeds 100-119: see the model card)."""


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "demo",
        help="start everything, send two instructions, show results",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_up_arguments(parser)
    parser.set_defaults(func=run, clock="lockstep")


def post(gateway: str, path: str, body: dict) -> dict:
    request = urllib.request.Request(
        f"{gateway}{path}",
        data=json.dumps(body).encode(),
        headers={"Content-Type": "application/json"},
    )
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read())


def follow(gateway: str, episode: str, say, timeout: float = 300.0) -> str | None:
    """Print the episode's phases from ``GET /events`` until it ends; returns its outcome."""
    deadline = time.monotonic() + timeout
    with urllib.request.urlopen(f"{gateway}/events", timeout=timeout) as stream:
        for raw in stream:
            line = raw.decode().strip()
            if not line.startswith("data:"):
                if time.monotonic() > deadline:
                    return None
                continue
            event = json.loads(line[5:])
            if event.get("episode") != episode:
                continue
            if event["kind"] == "phase":
                say(f"    phase {event['phase']} at t={event['time']:.2f} s")
            elif event["kind"] == "episode_ended":
                return event.get("outcome")
    return None


def _episodes(gateway: str, say) -> list[str | None]:
    outcomes = []
    for text, condition, seed in INSTRUCTIONS:
        say(f'instruction "{text}" (two-target, {condition}, seed {seed})')
        started = post(
            gateway,
            "/episodes",
            {
                "task": "two-target",
                "condition": condition,
                "seed": seed,
                "mode": "autonomous",
                "instruction": text,
            },
        )
        outcome = follow(gateway, started["status"]["episode"], say)
        say(f"    outcome: {outcome}")
        outcomes.append(outcome)
    return outcomes


def run(args: argparse.Namespace) -> int:
    from bivla.deploy.launcher import running

    def say(line: str) -> None:
        print(line, flush=True)

    if not (Path(args.checkpoint) / "config.json").is_file():
        say(f"bivla demo: no policy checkpoint at {args.checkpoint}: train one with "
            "`bivla train ... --out DIR` and pass --checkpoint DIR")  # fmt: skip
        return 2
    gateway = f"http://127.0.0.1:{args.gateway_port}"
    with open(os.devnull, "w") as quiet:  # service logs stay in the launcher's per-service tail
        launcher, endpoint = launcher_for(args, out=quiet)
        say("starting router, language, policy, robot, recorder, gateway ...")
        with running(launcher, endpoint, args.timeout):
            outcomes = _episodes(gateway, say)
    say(f"web page: {gateway}/ (run `bivla up` to keep it)  recordings: "
        f"{args.data}/recordings  topics: `bivla topics`")  # fmt: skip
    return 0 if all(outcome is not None for outcome in outcomes) else 1
