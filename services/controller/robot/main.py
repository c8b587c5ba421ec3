"""The robot service's wiring: settings -> session -> declarations -> 1 kHz loop.

:func:`serve` takes typed settings; :mod:`services.controller.robot.cli` reads them from the flags
(``python -m services.controller``, ``bivla robot``).
"""

from __future__ import annotations

import contextlib
import logging
import sys
from pathlib import Path

from bivla import keys
from bivla.bus import BusSettings, Presence, Service, open_session
from bivla.errors import ConfigError
from bivla.lifecycle import shutdown_on_signals
from bivla.messages import ControlRequest
from services.arms.mirror import plant_factory
from services.arms.settings import ArmsSettings
from services.controller.robot.robot import Robot
from services.controller.robot.settings import RobotSettings
from services.controller.robot.transport import ControlHandler, Outbox, PolicyLink
from services.controller.runtime.runstats import run_stats, write_json
from services.controller.streaming.loop_side import StreamerProcess, child_bus_env

log = logging.getLogger("bivla.robot")
SWITCH_INTERVAL_S = 1e-4


def serve(
    settings: RobotSettings,
    bus: BusSettings,
    stats_out: Path | None = None,
    arms: ArmsSettings | None = None,
) -> int:
    """Run the robot on the network until SIGINT/SIGTERM; at exit write the run's figures to
    ``stats_out`` (JSON) when given. ``arms``: which arms it drives (default the simulated
    ones). Returns the exit status (0).

    Raises:
        ConfigError: real arms on the lockstep clock.
    """
    arms = arms or ArmsSettings()
    if arms.arms != "sim" and settings.clock != "realtime":
        raise ConfigError(f"--arms {arms.arms} runs on the realtime clock, not {settings.clock}")
    # Another thread holding the GIL delays the 1 kHz thread by up to the switch interval
    # (5 ms by default); 0.1 ms keeps that under the tick budget.
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    with (
        shutdown_on_signals() as stop,
        plant_factory(arms) as plants,  # real arms: torque on now, off at exit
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
        robot = Robot(settings, outputs, policy, frames, frames_wanted, plant_factory=plants)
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
            if stats_out is not None:
                write_json(stats_out, _stats(robot, outbox, policy, streamer))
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
