"""Which arms the robot drives and how to reach them (environment prefix ``BIVLA_ARMS_``)."""

from __future__ import annotations

from pathlib import Path
from typing import Final, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from bivla.errors import ConfigError
from services.arms.units import MODEL_NAMES, MotorUnits

BAUD_RATES: Final = (57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)
"""Rates both the X-series motors and the SDK's port handler support."""
ARMS: Final = ("leader", "follower")
OMX_IDS: Final = (11, 12, 13, 14, 15)
"""The OpenManipulator-X's shipped IDs: joint1..joint4, then the gripper."""

Vec5 = tuple[float, float, float, float, float]


class ArmsSettings(BaseSettings):
    """The arm pair of the robot service.

    Attributes:
        arms: ``sim`` (the MuJoCo workcell) or ``dynamixel`` (two real arms).
        leader_port, follower_port: serial devices of the two U2D2 adapters (one arm each).
        baud: bus bit rate, bit/s (every motor must be set to it; 57600 as shipped).
        leader_ids, follower_ids: motor IDs of joint1..joint4 and the gripper.
        joint_model, gripper_model: motor models (``xm430-w350``, ``xc330-t288``).
        calibration: the calibration file (``bivla arms calibrate``); required for dynamixel.
        angle_min, angle_max: the backend's hard range per joint, rad (gripper m). Beyond it
            torque goes off. Wider than the controller's own limits, which fault first.
        max_current: most current the backend passes on, per joint, A (in the seam's units:
            the gripper's is the simulated slide's).
        bus_watchdog_ms: each motor stops driving when no instruction came for this long
            (0: off; a multiple of 20 ms up to 5000).
        latency_ms: the USB adapter's latency timer, ms; a status packet is awaited 2 x this
            + 2 ms (16 as an FTDI adapter ships; 1 after the udev rule of docs/hardware.md).
    """

    model_config = SettingsConfigDict(env_prefix="BIVLA_ARMS_", extra="forbid")

    arms: Literal["sim", "dynamixel"] = "sim"
    leader_port: str | None = None
    follower_port: str | None = None
    baud: int = 4_000_000
    leader_ids: tuple[int, int, int, int, int] = OMX_IDS
    follower_ids: tuple[int, int, int, int, int] = OMX_IDS
    joint_model: str = "xm430-w350"
    gripper_model: str = "xm430-w350"
    calibration: Path | None = None
    angle_min: Vec5 = (-3.24, -1.6, -1.6, -1.8, -0.012)
    angle_max: Vec5 = (3.24, 1.6, 1.5, 2.07, 0.021)
    max_current: Vec5 = (2.3, 2.3, 2.3, 2.3, 1.4)
    bus_watchdog_ms: int = Field(100, ge=0, le=5000)
    latency_ms: float = Field(16.0, ge=0.0, le=500.0)

    @field_validator("baud")
    @classmethod
    def _baud(cls, value: int) -> int:
        if value not in BAUD_RATES:
            raise ValueError(f"must be one of {', '.join(map(str, BAUD_RATES))}")
        return value

    @field_validator("leader_ids", "follower_ids")
    @classmethod
    def _ids(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        if len(set(value)) != len(value) or not all(1 <= i <= 252 for i in value):
            raise ValueError("needs 5 distinct IDs in 1..252")
        return value

    @field_validator("joint_model", "gripper_model")
    @classmethod
    def _model(cls, value: str) -> str:
        if value.lower() not in MODEL_NAMES:
            raise ValueError(f"known models: {', '.join(MODEL_NAMES)}")
        return value.lower()

    @field_validator("bus_watchdog_ms")
    @classmethod
    def _watchdog(cls, value: int) -> int:
        if value % 20:
            raise ValueError("must be a multiple of 20 ms (the register's unit)")
        return value

    @model_validator(mode="after")
    def _ranges(self) -> ArmsSettings:
        if any(lo >= hi for lo, hi in zip(self.angle_min, self.angle_max, strict=True)):
            raise ValueError("angle_min must be < angle_max for every joint")
        if any(not 0 < a <= 10 for a in self.max_current):
            raise ValueError("max_current must be in (0, 10] A for every joint")
        return self

    def motors(self) -> tuple[MotorUnits, ...]:
        """The five motors' figures, joint1..joint4 then the gripper."""
        return (MODEL_NAMES[self.joint_model],) * 4 + (MODEL_NAMES[self.gripper_model],)

    def ports(self) -> dict[str, str]:
        """``{"leader": port, "follower": port}``; raises ``ConfigError`` when one is unset."""
        ports = {"leader": self.leader_port, "follower": self.follower_port}
        missing = [f"BIVLA_ARMS_{k.upper()}_PORT (--{k}-port)" for k, v in ports.items() if not v]
        if missing:
            raise ConfigError(f"the dynamixel arms need {' and '.join(missing)}")
        return {k: str(v) for k, v in ports.items()}
