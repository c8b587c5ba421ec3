"""Typed configuration of the bilateral controller: every gain, cut-off and limit, with units.

All per-joint fields are 5-tuples in :data:`bivla.joints.JOINT_NAMES` order (``joint1`` ..
``joint4`` revolute, ``gripper`` a linear slide). For the gripper read rad as m, N*m as N and
kg*m^2 as kg. The controller only uses *nominal* parameters (``J_n``, ``K_t``, friction and
gravity models); the plant's true values may differ and the disturbance observer absorbs the rest.

Defaults come from the OpenManipulator-X facts (ROBOTIS model: armature 0.1, frictionloss 0.1,
XM430-W350 stall torque 4.1 N*m at 2.3 A, XL430-W250 1.5 N*m at 1.4 A) and were tuned on the
MuJoCo workcell at a 1 ms tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from bivla.errors import ConfigError
from bivla.joints import N_JOINTS

Vec5 = tuple[float, float, float, float, float]


def _check_vec(owner: str, name: str, value: Any, positive: bool) -> None:
    if not isinstance(value, tuple) or len(value) != N_JOINTS:
        raise ConfigError(f"{owner}.{name} must be a tuple of {N_JOINTS} floats, got {value!r}")
    for v in value:
        if not math.isfinite(float(v)) or (positive and float(v) <= 0.0):
            kind = "finite and > 0" if positive else "finite"
            raise ConfigError(f"{owner}.{name} must be {kind}, got {value!r}")


def _validate_vectors(obj: Any, positive: tuple[str, ...]) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, tuple):
            _check_vec(type(obj).__name__, f.name, value, f.name in positive)


@dataclass(frozen=True)
class MotorConfig:
    """Nominal motor and joint model (what a real controller knows from datasheets).

    Attributes:
        inertia: nominal inertia ``J_n`` seen at the joint, kg*m^2 (gripper: kg).
        torque_constant: ``K_t``, N*m/A (gripper: N/A, after its rack).
        current_limit: saturation of the current command, A.
    """

    inertia: Vec5 = (0.105, 0.115, 0.108, 0.102, 0.2)
    torque_constant: Vec5 = (4.1 / 2.3, 4.1 / 2.3, 4.1 / 2.3, 4.1 / 2.3, 1.5 / 1.4)
    current_limit: Vec5 = (2.3, 2.3, 2.3, 2.3, 1.4)

    def validate(self) -> None:
        _validate_vectors(self, ("inertia", "torque_constant", "current_limit"))


@dataclass(frozen=True)
class ObserverConfig:
    """Cut-off frequencies of the velocity filter and the observers, rad/s.

    Attributes:
        velocity_cutoff: pseudo-differentiation ``g_v * s / (s + g_v)`` of the encoder angle.
        dob_cutoff: disturbance observer low-pass ``g / (s + g)``.
        rfob_cutoff: reaction-force observer low-pass.
    """

    velocity_cutoff: Vec5 = (300.0, 300.0, 300.0, 300.0, 300.0)
    dob_cutoff: Vec5 = (300.0, 300.0, 300.0, 300.0, 300.0)
    rfob_cutoff: Vec5 = (150.0, 150.0, 150.0, 150.0, 150.0)

    def validate(self) -> None:
        _validate_vectors(self, tuple(f.name for f in fields(self)))


@dataclass(frozen=True)
class FrictionConfig:
    """Nominal friction ``tau = coulomb * tanh(v / smoothing) + viscous * v`` removed by the RFOB.

    Attributes:
        coulomb: Coulomb friction, N*m (gripper: N).
        viscous: viscous friction, N*m*s/rad (gripper: N*s/m).
        smoothing: velocity where the Coulomb term reaches tanh(1) of its value, rad/s (m/s).
    """

    coulomb: Vec5 = (0.1, 0.1, 0.1, 0.1, 0.2)
    viscous: Vec5 = (0.0, 0.0, 0.0, 0.0, 0.0)
    smoothing: Vec5 = (0.02, 0.02, 0.02, 0.02, 0.002)

    def validate(self) -> None:
        _validate_vectors(self, ("smoothing",))
        if min(self.coulomb) < 0.0 or min(self.viscous) < 0.0:
            raise ConfigError("FrictionConfig.coulomb and .viscous must be >= 0")


@dataclass(frozen=True)
class GravityConfig:
    """Nominal planar gravity model of joints 2-4 (axes horizontal; joint1 and gripper see none).

    Each link is given in the frame of the joint that moves it: ``x`` along the arm at zero
    angle, ``z`` up; a positive joint angle turns ``z`` toward ``x`` (MuJoCo y-axis rotation).

    Attributes:
        link_origin: (x, z) of joint 3 in the joint-2 frame, and of joint 4 in the joint-3 frame, m.
        com: (x, z) of the centre of mass moved by joints 2, 3 and 4 in their own frames, m.
        mass: masses moved by joints 2, 3 and 4 (joint 4's includes the fingers), kg.
        gravity: gravitational acceleration, m/s^2.
    """

    link_origin: tuple[tuple[float, float], tuple[float, float]] = ((0.024, 0.128), (0.124, 0.0))
    com: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
        (0.0103, 0.1017),
        (0.0909, 0.0002),
        (0.0447, 0.0088),
    )
    mass: tuple[float, float, float] = (0.1385, 0.1327, 0.1453)
    gravity: float = 9.81

    def validate(self) -> None:
        if min(self.mass) < 0.0 or not self.gravity >= 0.0:
            raise ConfigError("GravityConfig.mass and .gravity must be >= 0")


@dataclass(frozen=True)
class GainConfig:
    """Gains of the 4-channel law and of the hold/fault behaviour.

    Attributes:
        kp: position gain of the differential mode, 1/s^2.
        kd: velocity gain of the differential mode, 1/s.
        kf: force gain of the common mode, rad/s^2 per N*m (gripper: m/s^2 per N).
        hold_kp: position gain while holding a pose, 1/s^2.
        hold_kd: velocity gain while holding a pose, 1/s.
        fault_kd: velocity damping of the fault stop, 1/s.
        acc_limit: bound of every acceleration reference, rad/s^2 (gripper: m/s^2).
    """

    kp: Vec5 = (900.0, 900.0, 900.0, 900.0, 900.0)
    kd: Vec5 = (60.0, 60.0, 60.0, 60.0, 60.0)
    kf: Vec5 = (30.0, 30.0, 30.0, 30.0, 15.0)
    hold_kp: Vec5 = (400.0, 400.0, 400.0, 400.0, 400.0)
    hold_kd: Vec5 = (40.0, 40.0, 40.0, 40.0, 40.0)
    fault_kd: Vec5 = (20.0, 20.0, 20.0, 20.0, 20.0)
    acc_limit: Vec5 = (200.0, 200.0, 200.0, 200.0, 20.0)

    def validate(self) -> None:
        _validate_vectors(self, ("acc_limit",))
        for f in fields(self):
            if min(getattr(self, f.name)) < 0.0:
                raise ConfigError(f"GainConfig.{f.name} must be >= 0")


@dataclass(frozen=True)
class LimitConfig:
    """Limits enforced every tick.

    Attributes:
        angle_min, angle_max: joint range, rad (gripper: m).
        angle_margin: a measured angle this far past the range latches ``fault``, rad (m).
        velocity_max: bound of velocity references; a measured speed past it latches ``fault``,
            rad/s (m/s).
        torque_max: bound of external-torque references (autonomous leader torque), N*m (N).
        saturation_fault_s: a current held in saturation this long latches ``fault``, s.
    """

    angle_min: Vec5 = (-3.14159, -1.5, -1.5, -1.7, -0.01)
    angle_max: Vec5 = (3.14159, 1.5, 1.4, 1.97, 0.019)
    angle_margin: Vec5 = (0.05, 0.05, 0.05, 0.05, 0.003)
    velocity_max: Vec5 = (4.8, 4.8, 4.8, 4.8, 0.2)
    torque_max: Vec5 = (4.1, 4.1, 4.1, 4.1, 1.5)
    saturation_fault_s: float = 0.5

    def validate(self) -> None:
        _validate_vectors(self, ("angle_margin", "velocity_max", "torque_max"))
        if any(lo >= hi for lo, hi in zip(self.angle_min, self.angle_max, strict=True)):
            raise ConfigError("LimitConfig.angle_min must be < angle_max for every joint")
        if not self.saturation_fault_s > 0.0:
            raise ConfigError("LimitConfig.saturation_fault_s must be > 0")


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the bilateral controller needs. ``dt`` is the control period, s."""

    dt: float = 0.001
    motor: MotorConfig = field(default_factory=MotorConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    friction: FrictionConfig = field(default_factory=FrictionConfig)
    gravity: GravityConfig = field(default_factory=GravityConfig)
    gains: GainConfig = field(default_factory=GainConfig)
    limits: LimitConfig = field(default_factory=LimitConfig)

    def validate(self) -> ControllerConfig:
        """Raise :class:`bivla.errors.ConfigError` naming the bad field; return ``self``."""
        if not (math.isfinite(self.dt) and 0.0 < self.dt <= 0.01):
            raise ConfigError(f"ControllerConfig.dt must be in (0, 0.01] s, got {self.dt!r}")
        for part in (self.motor, self.observer, self.friction, self.gravity, self.gains):
            part.validate()
        self.limits.validate()
        return self

    @classmethod
    def for_encoders(cls) -> ControllerConfig:
        """Cut-offs for real 4096-count encoders (1.5 mrad steps, as on the XM430).

        The defaults (300/300/150 rad/s) suit exact simulated angles; a quantised angle
        differentiated at 300 rad/s gives ~0.4 rad/s steps and torque estimates that jitter
        by N*m. Velocity and DOB at 60 rad/s, RFOB at 30 rad/s keep the jitter ~0.1 N*m.
        """
        base = cls()
        observer = ObserverConfig(
            velocity_cutoff=(60.0,) * 5, dob_cutoff=(60.0,) * 5, rfob_cutoff=(30.0,) * 5
        )
        return replace(base, observer=observer).validate()

    def with_motor(self, **changes: Vec5) -> ControllerConfig:
        """Copy with some :class:`MotorConfig` fields replaced (e.g. from a motor spec)."""
        return replace(self, motor=replace(self.motor, **changes)).validate()
