"""The recorder's wiring: settings -> session -> subscription, queryables,
presence -> run until SIGINT/SIGTERM (``python -m services.recorder`` parses its flags in
``__main__``)."""

from __future__ import annotations

import logging

from bivla import keys
from bivla.bus import BusSettings, Presence, Service, Subscription, open_session
from bivla.bus.subscriber import Received
from bivla.lifecycle import shutdown_on_signals
from bivla.messages import Empty, EpisodeList, Message
from services.recorder.recording.recorder import Recorder
from services.recorder.recording.settings import RecorderSettings

log = logging.getLogger("services.recorder")
POLL_S = 0.05


def run(settings: RecorderSettings, bus: BusSettings) -> bool:
    """Record until a signal arrives; the running episode's log is finished before exit.
    Returns ``False`` when the dataset writer was still busy (see ``__main__``)."""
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
        finished = recorder.close(timeout=0.8)
    return finished


def _deliver(recorder: Recorder, received: Received) -> None:
    recorder.on_message(received.key, received.message, received.received_at, received.payload)
