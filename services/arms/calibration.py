"""Calibration: how each motor's position counts map to the simulator's joint angles.

A joint's angle is ``direction * (counts - zero) * 2*pi/4096`` rad, where ``zero`` is what the
motor reads with the arm in the simulator's zero pose (every joint at 0 rad: the
OpenManipulator-X's own zero pose, where a stock arm reads 2048 on every joint). The gripper
slide is ``direction * (counts - zero) * 2*pi/4096 * gripper_m_per_rad`` m; ``bivla arms
calibrate`` measures it from the gripper closed (the simulator's -0.010 m) and fully open
(+0.019 m). The file is JSON::

    {"format": "bivla-arms-calibration", "version": 1,
     "leader":   {"zero": [2048, 2048, 2048, 2048, 2310], "direction": [1, 1, 1, 1, -1],
                  "gripper_m_per_rad": 0.0152},
     "follower": {...}}
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Final, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from bivla.joints import N_JOINTS
from services.arms.errors import CalibrationError
from services.arms.units import RAD_PER_COUNT

FORMAT: Final = "bivla-arms-calibration"
MAX_FILE_BYTES: Final = 64 * 1024
GRIPPER_CLOSED_M: Final = -0.010
GRIPPER_OPEN_M: Final = 0.019
"""The simulated slide's closed and open ends (services/simulator/assets/open_manipulator_x)."""
MIN_GRIPPER_TRAVEL_COUNTS: Final = 50
Counts = tuple[int, int, int, int, int]
Sign = Literal[-1, 1]


class ArmCalibration(BaseModel):
    """One arm: ``zero`` counts (joint1..joint4, gripper), ``direction`` +-1, the gripper's
    slide per motor angle, m/rad."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    zero: tuple[int, int, int, int, int]
    direction: tuple[Sign, Sign, Sign, Sign, Sign] = (1, 1, 1, 1, 1)
    gripper_m_per_rad: float = Field(0.015, gt=0.0, le=0.1)

    def scale(self) -> np.ndarray:
        """(5,) seam units (rad; m for the gripper) per count, signed."""
        scale = np.full(N_JOINTS, RAD_PER_COUNT) * np.asarray(self.direction, dtype=np.float64)
        scale[-1] *= self.gripper_m_per_rad
        return scale

    def angles(self, counts: np.ndarray) -> np.ndarray:
        """(5,) Present Position counts -> (5,) angles, rad (gripper m)."""
        return (counts - np.asarray(self.zero)) * self.scale()

    def counts(self, angles: np.ndarray) -> np.ndarray:
        """(5,) angles -> (5,) counts (the inverse of :meth:`angles`, rounded)."""
        return np.rint(np.asarray(angles) / self.scale() + np.asarray(self.zero)).astype(int)


class Calibration(BaseModel):
    """Both arms' calibration, as saved in the file."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    format: Literal["bivla-arms-calibration"] = FORMAT
    version: Literal[1] = 1
    leader: ArmCalibration
    follower: ArmCalibration

    def arm(self, name: str) -> ArmCalibration:
        return self.leader if name == "leader" else self.follower


def measure(zero_pose: Counts, gripper_open: int, directions: Counts) -> ArmCalibration:
    """An arm's calibration from its counts in the zero pose (gripper closed) and its gripper
    counts fully open. ``directions`` of the joints are given; the gripper's is measured.

    Raises:
        CalibrationError: the gripper moved less than 50 counts between the two readings.
    """
    closed = zero_pose[-1]
    travel = gripper_open - closed
    if abs(travel) < MIN_GRIPPER_TRAVEL_COUNTS:
        raise CalibrationError(
            f"the gripper moved {travel} counts between closed and open; open it fully "
            "(at least 50 counts) for the second reading"
        )
    m_per_rad = (GRIPPER_OPEN_M - GRIPPER_CLOSED_M) / (abs(travel) * RAD_PER_COUNT)
    sign: Sign = 1 if travel > 0 else -1
    zero = closed - sign * round(GRIPPER_CLOSED_M / (m_per_rad * RAD_PER_COUNT))
    return ArmCalibration(
        zero=(*zero_pose[:4], zero),
        direction=(*directions[:4], sign),
        gripper_m_per_rad=m_per_rad,
    )


def load(path: Path) -> Calibration:
    """Read and validate a calibration file.

    Raises:
        CalibrationError: missing, larger than 64 KiB, not JSON, or a field is invalid (named).
    """
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise CalibrationError(f"{path}: {size} bytes; a calibration file is < 64 KiB")
        raw = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise CalibrationError(
            f"cannot read the calibration {path}: {exc.strerror}; make one with "
            "`bivla arms calibrate`"
        ) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CalibrationError(f"{path} is not JSON: {exc}") from None
    try:
        return Calibration.model_validate(raw)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(map(str, e['loc'])) or 'file'}={e.get('input')!r}: {e['msg']}"
            for e in exc.errors()
        )
        raise CalibrationError(f"invalid calibration {path}: {problems}") from None


def save(calibration: Calibration, path: Path) -> None:
    """Write the file atomically (a reader never sees half of it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(calibration.model_dump_json(indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)
