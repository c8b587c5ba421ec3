"""A synthetic episode as the robot would publish it: events, 1 kHz joints, 100 Hz frames.

Images encode their frame number in their brightness (``level(i)``), so alignment survives
JPEG and h264 and can be checked after decoding.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np

from bivla import keys
from bivla.messages import Event, Frame, JointSample, Message
from services.recorder.episode.images import rgb_to_jpeg

WIDTH, HEIGHT = 64, 48


def level(frame_number: int) -> int:
    """Grey level of frame ``frame_number`` (steps of 8 wrap every 30 frames)."""
    return 16 + 8 * (frame_number % 28)


def image(frame_number: int, camera: str) -> np.ndarray:
    img = np.full((HEIGHT, WIDTH, 3), level(frame_number), np.uint8)
    img[:, :, 2 if camera == "overhead" else 0] = 128
    return img


def state(tick: int, arm: int) -> np.ndarray:
    """A (3, 5) joint state that differs at every tick and between arms."""
    base = np.arange(15, dtype=np.float64).reshape(3, 5)
    return np.sin(tick * 1e-3 * (1 + base) + arm) + 0.001 * tick


def joint(tick: int, episode: str | None) -> JointSample:
    return JointSample(
        time=tick / 1000,
        seq=tick,
        mode="teleop",
        leader=state(tick, 0),
        follower=state(tick, 1),
        episode=episode,
    )


def frame(tick: int, camera: str, episode: str | None) -> Frame:
    number = tick // 10
    data = rgb_to_jpeg(image(number, camera), quality=95)
    return Frame(
        time=tick / 1000,
        seq=number,
        camera=camera,
        encoding="jpeg",
        width=WIDTH,
        height=HEIGHT,
        data=data,
        episode=episode,
    )


def started(episode: str, tick: int, condition: str = "up", seed: int = 1) -> Event:
    word = "upward" if condition == "up" else "downward"
    detail = {
        "task": "two_target",
        "condition": condition,
        "seed": seed,
        "instruction": f"put ball {word}",
        "mode": "teleop",
    }
    return Event(
        time=tick / 1000,
        wall_time=time.time(),
        robot="omx0",
        kind="episode_started",
        episode=episode,
        detail=detail,
    )


def ended(episode: str, tick: int, outcome: str = "success") -> Event:
    return Event(
        time=tick / 1000,
        wall_time=time.time(),
        robot="omx0",
        kind="episode_ended",
        episode=episode,
        outcome=outcome,
    )


def episode_stream(
    episode: str,
    start_tick: int,
    ticks: int,
    condition: str = "up",
    outcome: str | None = "success",
) -> Iterator[tuple[str, Message]]:
    """``(key, message)`` in publish order: start event, ticks of joints (a frame of each camera
    every 10th tick, after that tick's joints), end event (unless ``outcome`` is None)."""
    yield keys.events(), started(episode, start_tick, condition)
    for tick in range(start_tick, start_tick + ticks):
        yield keys.joints(), joint(tick, episode)
        if tick % 10 == 0:
            for camera in keys.CAMERAS:
                yield keys.camera(camera), frame(tick, camera, episode)
    if outcome is not None:
        yield keys.events(), ended(episode, start_tick + ticks, outcome)
