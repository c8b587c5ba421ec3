"""``python -m services.recorder``: wire settings -> session -> subscription, queryables,
presence -> run until SIGINT/SIGTERM."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from bivla import keys
from bivla.bus import BusSettings, Presence, Service, Subscription, open_session
from bivla.bus.subscriber import Received
from bivla.errors import BivlaError
from bivla.lifecycle import shutdown_on_signals
from bivla.messages import Empty, EpisodeList, Message
from bivla.settings import load_settings
from services.recorder.recorder import Recorder
from services.recorder.settings import RecorderSettings

log = logging.getLogger("services.recorder")
POLL_S = 0.05


def run(settings: RecorderSettings, bus: BusSettings) -> None:
    """Record until a signal arrives; the running episode's log is finished before exit."""
    recorder = Recorder(settings)
    log.info("recording %s into %s", keys.robot_wildcard(settings.robot), settings.root)
    try:
        with shutdown_on_signals() as stop, open_session(bus) as session:
            subscription = Subscription(
                session,
                keys.robot_wildcard(settings.robot),
                lambda r: _deliver(recorder, r),
                capacity=settings.queue_capacity,
                name="recorder",
            )

            def status(request: Message, key: str) -> Message:
                stats = subscription.stats
                return recorder.status(stats.dropped, stats.malformed)

            def episodes(request: Message, key: str) -> Message:
                return EpisodeList(episodes=recorder.episode_ids())

            with (
                subscription,
                Service(session, keys.RECORDER_STATUS, Empty, status),
                Service(session, keys.RECORDER_EPISODES, Empty, episodes),
                Presence(session, "recorder") as presence,
            ):
                while not stop.wait(POLL_S):
                    recorder.poll()
                    presence.beat("recording" if recorder.status().recording else "idle")
    finally:
        recorder.close(timeout=0.8)


def _deliver(recorder: Recorder, received: Received) -> None:
    recorder.on_message(received.key, received.message, received.received_at, received.payload)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m services.recorder", description="Record every episode: MCAP + dataset."
    )
    parser.add_argument("--root", help="output folder (BIVLA_RECORDER_ROOT)")
    parser.add_argument("--robot", help="robot id (BIVLA_RECORDER_ROBOT)")
    parser.add_argument("--log-level", default="INFO")
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s"
    )
    try:
        settings = load_settings(RecorderSettings, root=args.root, robot=args.robot)
        run(settings, load_settings(BusSettings))
    except BivlaError as exc:
        print(f"recorder: error: {exc}", file=sys.stderr)
        return 2
    return 0
