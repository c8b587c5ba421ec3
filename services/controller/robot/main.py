"""Entry point of the robot service: settings -> session -> declarations -> 1 kHz loop.

Run as ``python -m services.controller`` or ``bivla robot``.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Sequence

from bivla import keys
from bivla.bus import BusSettings, Presence, Service, open_session
from bivla.cli.bus_args import bus_settings_from
from bivla.lifecycle import shutdown_on_signals
from bivla.messages import ControlRequest
from bivla.settings import load_settings
from services.controller.robot.cli import add_arguments
from services.controller.robot.robot import Robot
from services.controller.robot.settings import RobotSettings
from services.controller.robot.transport import ControlHandler, Outbox, PolicyLink
from services.controller.runtime.runstats import run_stats, write_json
from services.controller.streaming.loop_side import StreamerProcess, child_bus_env

log = logging.getLogger("bivla.robot")
SWITCH_INTERVAL_S = 1e-4


def serve(args: argparse.Namespace) -> int:
    settings = load_settings(
        RobotSettings,
        robot=args.robot,
        clock=args.clock,
        task=args.task,
        condition=args.condition,
        seed=args.seed,
    )
    bus: BusSettings = bus_settings_from(args)
    # Another thread holding the GIL delays the 1 kHz thread by up to the switch interval
    # (5 ms by default); 0.1 ms keeps that under the tick budget.
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    with (
        shutdown_on_signals() as stop,
        open_session(bus) as session,
        contextlib.ExitStack() as stack,
    ):
        outbox = Outbox(session, settings.robot)
        policy = PolicyLink(session, settings.policy_timeout_s)
        outputs, frames, streamer = outbox, None, None
        frames_wanted = outbox.frames_wanted  # lockstep: draw unwatched frames only when asked
        if settings.clock == "realtime":
            # publishing and rendering in a second process: they never hold the loop's GIL
            streamer = stack.enter_context(
                StreamerProcess(
                    settings.robot,
                    settings.frame_settings(),
                    child_bus_env(bus),
                    avoid_cpu=settings.loop_cpu,
                )
            )
            outputs, frames = streamer.outputs(outbox.event), streamer.frame_source
        robot = Robot(settings, outputs, policy, frames, frames_wanted)
        handler = ControlHandler(
            session, robot.submit, robot.status_snapshot, settings.language_timeout_s
        )
        try:
            with (
                Service(
                    session, keys.control_all(settings.robot), ControlRequest, handler, workers=2
                ),
                Presence(session, "robot", settings.robot) as presence,
            ):
                log.info("robot %s up (%s clock)", settings.robot, settings.clock)
                try:
                    robot.run(stop, progress=_heartbeat(presence, streamer))
                finally:
                    robot.refuse_commands()  # before the control workers are joined
        finally:
            robot.close()
            policy.close()
            outbox.close()
            if args.stats_out is not None:
                write_json(args.stats_out, _stats(robot, outbox, policy, streamer))
    return 0


def _heartbeat(presence: Presence, streamer: StreamerProcess | None):
    def beat() -> None:
        presence.beat()
        if streamer is not None:
            streamer.check()

    return beat


def _stats(robot: Robot, outbox: Outbox, policy: PolicyLink, streamer: StreamerProcess | None):
    published, dropped = outbox.published, outbox.dropped
    if streamer is not None:
        published, dropped = published + streamer.published, dropped + streamer.lost
    return run_stats(robot.timer.stats(), published, dropped, policy.round_trips_ms,
                     policy.failures, robot.watchdog_holds, robot.episodes_run,
                     robot.loop_counters)  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m services.controller",
        description="The robot service: simulator + 1 kHz "
        "bilateral controller on the Zenoh network.",
    )
    add_arguments(parser)
    parser.add_argument("--log-level", default="INFO")
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s"
    )
    return serve(args)
