"""``bivla bench memory``: resident memory of every service, idle and during an episode.

Starts ``bivla up``'s topology (as ``bivla demo`` does, lockstep by default), samples the RSS
of each service's process tree (a realtime robot's streamer counts with the robot) every
``--interval`` s for ``--idle`` s with nothing running, then during one autonomous Two-Target
episode posted to the gateway (and ``--after`` s more, while the recorder writes it), and
prints JSON: per service the median and max MB of each phase.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 2**20


def register(sub: argparse._SubParsersAction) -> None:
    from bivla.cli.up import add_up_arguments

    parser = sub.add_parser(
        "memory",
        help="RSS of every service, idle and during an episode",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_up_arguments(parser)
    parser.add_argument("--idle", type=float, default=10.0, help="idle sampling time, s")
    parser.add_argument("--interval", type=float, default=0.5, help="sampling period, s")
    parser.add_argument(
        "--after",
        type=float,
        default=5.0,
        help="s the episode phase goes on after the outcome (the recorder writes the episode then)",
    )
    parser.set_defaults(func=run, clock="lockstep")


def tree_rss_mb(pid: int) -> float:
    """RSS of ``pid`` and its descendants, MB (0 for a process that is gone)."""
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            total += int(Path(f"/proc/{p}/statm").read_text().split()[1]) * PAGE_MB
            for task in Path(f"/proc/{p}/task").iterdir():
                todo += [int(c) for c in (task / "children").read_text().split()]
        except (OSError, ValueError):
            continue
    return total


class Sampler:
    """Samples ``pids`` (name -> pid) every ``interval`` s into the current phase's lists."""

    def __init__(self, pids: dict[str, int], interval: float) -> None:
        self.pids, self.interval = pids, interval
        self.samples: dict[str, dict[str, list[float]]] = {}
        self.phase = "idle"
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(self.interval):
            phase = self.samples.setdefault(self.phase, {})
            for name, pid in self.pids.items():
                phase.setdefault(name, []).append(tree_rss_mb(pid))

    def __enter__(self) -> Sampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def summary(self) -> dict[str, dict[str, dict[str, float]]]:
        """service -> phase -> median and max MB."""
        out: dict[str, dict[str, dict[str, float]]] = {name: {} for name in self.pids}
        for phase, per in self.samples.items():
            for name, values in per.items():
                out[name][phase] = {
                    "median_mb": round(float(np.median(values)), 1),
                    "max_mb": round(max(values), 1),
                }
        return out


def run(args: argparse.Namespace) -> int:
    from bivla.cli.demo import follow, post
    from bivla.cli.up import launcher_for
    from bivla.deploy.launcher import running

    gateway = f"http://127.0.0.1:{args.gateway_port}"
    with open(os.devnull, "w") as quiet:
        launcher, endpoint = launcher_for(args, out=quiet)
        print("starting the services ...", file=sys.stderr, flush=True)
        with running(launcher, endpoint, args.timeout):
            pids = {name: r.process.pid for name, r in launcher.running.items()}
            with Sampler(pids, args.interval) as sampler:
                time.sleep(args.idle)
                sampler.phase = "episode"
                body = {"task": "two-target", "condition": "up", "seed": 0,
                        "mode": "autonomous", "instruction": "put ball upward"}  # fmt: skip
                started = post(gateway, "/episodes", body)
                outcome = follow(gateway, started["status"]["episode"], lambda line: None)
                time.sleep(args.after)
    result = {"clock": args.clock, "episode_outcome": outcome, "rss": sampler.summary()}
    print(json.dumps(result, indent=2))
    return 0
