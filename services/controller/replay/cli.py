"""``bivla replay-policy EPISODE``: a policy server that replays a demonstration's leader.

EPISODE is a ``.npz`` demonstration (``--save`` writes one) or ``scripted:TASK:CONDITION:SEED``
(the scripted operator's teleop episode, run in-process first, ~10 s).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from bivla.cli.bus_args import add_bus_arguments, bus_settings_from
from services.simulator import gl

log = logging.getLogger("bivla.replay")


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "replay-policy",
        help="serve bivla/policy/chunk by replaying a demonstration's leader trajectory",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "episode", metavar="EPISODE", help="demo.npz or scripted:TASK:CONDITION:SEED"
    )
    parser.add_argument("--chunk-size", type=int, default=50, help="rows per chunk (100 Hz)")
    parser.add_argument("--save", type=Path, help="also write the demonstration to this .npz")
    parser.add_argument("--instance", help="replica id for bivla/alive/policy/<id>")
    add_bus_arguments(parser)
    parser.set_defaults(func=run)


def load_demonstration(spec: str):
    from services.controller.replay.policy import Demonstration, DemonstrationError

    if spec.startswith("scripted:"):
        parts = spec.split(":")
        if len(parts) != 4 or not parts[3].isdigit():
            raise DemonstrationError(f"{spec!r}: use scripted:TASK:CONDITION:SEED")
        from services.controller.replay.demo import scripted_demonstration

        return scripted_demonstration(parts[1], parts[2], int(parts[3]))
    return Demonstration.load(Path(spec))


def run(args: argparse.Namespace) -> int:
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    from bivla import keys
    from bivla.bus import Presence, Service, open_session
    from bivla.lifecycle import shutdown_on_signals
    from bivla.messages import Observation
    from services.controller.replay.policy import ReplayPolicy

    demo = load_demonstration(args.episode)
    if args.save:
        demo.save(args.save)
    policy = ReplayPolicy(demo, chunk_size=args.chunk_size)
    with shutdown_on_signals() as stop, open_session(bus_settings_from(args)) as session:
        with (
            Service(
                session,
                keys.POLICY_CHUNK,
                Observation,
                lambda obs, key: policy.predict(obs),
            ),
            Presence(session, "policy", args.instance),
        ):
            print(
                f"replay policy {policy.model_id} serving {keys.POLICY_CHUNK} "
                f"({demo.times[-1]:.2f} s, {args.chunk_size} rows/chunk)",
                file=sys.stderr,
                flush=True,
            )
            stop.wait()
    return 0
