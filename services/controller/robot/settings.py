"""Settings of the robot service (environment prefix ``BIVLA_ROBOT_``), read once at start."""

from __future__ import annotations

from typing import Final, Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from bivla import keys
from bivla.messages import MAX_CHUNK_ROWS, FrameEncoding
from services.controller.robot.executor import ExecutorConfig
from services.controller.sim.frames import FrameSettings

LOCKSTEP_IDLE_SPIN: Final = 0.0003
"""Busy-wait before each idle tick of a ``lockstep`` robot, s (it sleeps the rest)."""


class RobotSettings(BaseSettings):
    """How the robot (simulator + 1 kHz controller) runs.

    Attributes:
        robot: robot id in every key (``bivla/{robot}/...``).
        clock: ``realtime`` (1 kHz wall clock; policy latency is real) or ``lockstep`` (episodes
            run as fast as the CPU allows and wait for each policy reply; idle time is paced
            at 1 kHz either way).
        task, condition, seed: the scene loaded at start-up.
        camera_width, camera_height: published image size, px (native 640x360).
        camera_encoding: ``jpeg`` or ``raw`` RGB. jpeg_quality: 1..100.
        camera_period_s: camera period in sim time, s (0.01 = 100 Hz).
        requery_s, stale_timeout_s, ensemble, ensemble_m, latency_factor: the chunk executor (see
            :class:`~services.controller.robot.executor.ExecutorConfig`).
        max_chunk_rows: most rows an action chunk may hold; a longer one is refused (the
            follower holds, a watchdog event says why).
        hold_timeout_s: an autonomous episode whose follower holds longer than this (sim s)
            ends with outcome ``fault`` and the hold's cause (a dead policy does not keep the
            robot waiting until the time limit).
        policy_timeout_s: wall time a lockstep episode waits for a chunk before the watchdog
            holds the follower, s.
        language_timeout_s: wall time to wait for an embedding from the language service, s.
        spin_ms: realtime clock: busy-wait this long before each 1 kHz deadline, ms (1 = never
            sleep, the loop owns a core; lower shares the core at the cost of late ticks). The
            ``lockstep`` clock paces its idle time with a 0.3 ms spin, since idle timing does not
            change an outcome there.
        loop_nice: niceness of the 1 kHz loop thread (-20..19; 0 leaves it). Negative values
            need root or ``CAP_SYS_NICE``; when refused the robot logs it and runs at 0.
        loop_cpu: pin the 1 kHz loop thread to this CPU and keep the robot's streamer process
            off it (``None``: no pinning). With a spinning loop, a CPU of its own is what keeps
            other processes from preempting ticks.
    """

    model_config = SettingsConfigDict(env_prefix="BIVLA_ROBOT_", extra="forbid")

    robot: str = keys.DEFAULT_ROBOT
    clock: Literal["realtime", "lockstep"] = "realtime"
    task: str = "two-target"
    condition: str = "up"
    seed: int = Field(0, ge=0)
    camera_width: int = Field(224, ge=16, le=1920)
    camera_height: int = Field(126, ge=16, le=1080)
    camera_encoding: Literal["jpeg", "raw"] = "jpeg"
    jpeg_quality: int = Field(90, ge=1, le=100)
    camera_period_s: float = Field(0.01, gt=0, le=1.0)
    requery_s: float = Field(0.4, gt=0)
    stale_timeout_s: float = Field(1.0, gt=0)
    ensemble: bool = True
    ensemble_m: float = Field(0.01, ge=0)
    latency_factor: float = Field(1.5, ge=0)
    max_chunk_rows: int = Field(1000, ge=1, le=MAX_CHUNK_ROWS)
    hold_timeout_s: float = Field(5.0, gt=0)
    policy_timeout_s: float = Field(2.0, gt=0)
    language_timeout_s: float = Field(2.0, gt=0)
    spin_ms: float = Field(1.0, ge=0, le=1.0)
    loop_nice: int = Field(0, ge=-20, le=19)
    loop_cpu: int | None = Field(None, ge=0)

    def spin_margin(self) -> float:
        """The loop timer's busy-wait before each deadline, s."""
        return self.spin_ms * 1e-3 if self.clock == "realtime" else LOCKSTEP_IDLE_SPIN

    @field_validator("robot")
    @classmethod
    def _robot(cls, value: str) -> str:
        return keys.segment(value, "robot")

    def frame_settings(self) -> FrameSettings:
        return FrameSettings(
            self.camera_width,
            self.camera_height,
            FrameEncoding(self.camera_encoding),
            self.jpeg_quality,
        )

    def executor(self) -> ExecutorConfig:
        return ExecutorConfig(
            requery_s=self.requery_s,
            stale_timeout_s=self.stale_timeout_s,
            ensemble=self.ensemble,
            ensemble_m=self.ensemble_m,
            latency_factor=self.latency_factor,
            max_rows=self.max_chunk_rows,
        )
