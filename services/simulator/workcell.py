"""The simulated workcell: MjModel/MjData of one task's scene with named per-arm accessors.

Everything is looked up by name (``follower/joint1``, ``ball``, ...), never by raw index. Units:
joint angles rad (gripper m), velocities rad/s (m/s), torques N*m (gripper N); arrays are (5,)
in :data:`bivla.joints.JOINT_NAMES` order.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from bivla.joints import JOINT_NAMES
from services.simulator.assets import FOLLOWER_PREFIX, LEADER_PREFIX, build_model
from services.simulator.errors import SceneError, UnknownNameError
from services.simulator.judge import SimState
from services.simulator.layout import Layout
from services.simulator.motor import MotorModel


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise UnknownNameError(f"no {kind.name.removeprefix('mjOBJ_').lower()} named {name!r}")
    return int(index)


class Arm:
    """One OpenManipulator-X instance (``prefix`` ``"follower/"`` or ``"leader/"``)."""

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, prefix: str, motors: MotorModel
    ) -> None:
        self.prefix = prefix
        self.motors = motors
        self._data = data
        joints = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + n) for n in JOINT_NAMES]
        mimic = _id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + "gripper_mimic")
        self._qadr = np.array([model.jnt_qposadr[j] for j in joints])
        self._dadr = np.array([model.jnt_dofadr[j] for j in joints])
        self._mimic_q = int(model.jnt_qposadr[mimic])
        self._mimic_d = int(model.jnt_dofadr[mimic])
        self._act = np.array(
            [_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + n) for n in JOINT_NAMES]
        )
        self._tcp = _id(model, mujoco.mjtObj.mjOBJ_SITE, prefix + "tcp")
        self._base = _id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + "link1")
        self._current = np.zeros(len(JOINT_NAMES))

    def angles(self) -> NDArray[np.float64]:
        """(5,) joint angles (rad; gripper slide m)."""
        return self._data.qpos[self._qadr].copy()

    def velocities(self) -> NDArray[np.float64]:
        """(5,) joint velocities (rad/s; m/s)."""
        return self._data.qvel[self._dadr].copy()

    def set_current(self, current: NDArray[np.float64]) -> None:
        """Command motor currents (5,) (A); the motor model saturates and maps them to ctrl."""
        self._current = self.motors.saturate_current(np.asarray(current, dtype=np.float64))
        # = motors.torque(self._current): the current is saturated already, and saturating
        # again gives the same bits (a clip of a clipped value is the value)
        self._data.ctrl[self._act] = self.motors.kt * self._current

    def set_torque(self, torque: NDArray[np.float64]) -> None:
        """Command torques (5,) (N*m; N), through the current the motor model needs."""
        self.set_current(self.motors.current(torque))

    def commanded_current(self) -> NDArray[np.float64]:
        """(5,) the current last commanded (A), after saturation."""
        return self._current.copy()

    def motor_torque(self) -> NDArray[np.float64]:
        """(5,) torque the motors apply now (N*m; N)."""
        return self._data.actuator_force[self._act].copy()

    def set_external_torque(self, torque: NDArray[np.float64]) -> None:
        """Apply an external torque (5,) (N*m; N) on the joints, e.g. an operator's hand
        (``qfrc_applied``; stays until changed)."""
        self._data.qfrc_applied[self._dadr] = np.asarray(torque, dtype=np.float64)

    def gravity_torque(self) -> NDArray[np.float64]:
        """(5,) MuJoCo's bias force ``qfrc_bias`` (gravity + Coriolis) at the joints (N*m; N)."""
        return self._data.qfrc_bias[self._dadr].copy()

    def set_state(
        self, angles: NDArray[np.float64], velocities: NDArray[np.float64] | None = None
    ) -> None:
        """Place the arm kinematically (angles (5,), velocities (5,) default 0); mimic follows.
        Call :meth:`Workcell.forward` afterwards."""
        q = np.asarray(angles, dtype=np.float64)
        v = np.zeros(len(JOINT_NAMES)) if velocities is None else np.asarray(velocities)
        self._data.qpos[self._qadr] = q
        self._data.qvel[self._dadr] = v
        self._data.qpos[self._mimic_q] = q[-1]
        self._data.qvel[self._mimic_d] = v[-1]

    def tcp_position(self) -> NDArray[np.float64]:
        """(3,) world position of the tool centre point between the finger pads (m)."""
        return self._data.site_xpos[self._tcp].copy()

    def base_position(self) -> NDArray[np.float64]:
        """(3,) world position of the arm base (m)."""
        return self._data.xpos[self._base].copy()


@dataclass(frozen=True)
class BallPose:
    """A ball's world position (3,) m, quaternion (4,) wxyz and linear velocity (3,) m/s."""

    pos: NDArray[np.float64]
    quat: NDArray[np.float64]
    vel: NDArray[np.float64]


class Workcell:
    """A task's scene: ``model``, ``data``, ``follower`` and ``leader`` arms, the balls."""

    def __init__(self, model: mujoco.MjModel, layout: Layout) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.layout = layout
        motors = MotorModel.omx()
        self.follower = Arm(model, self.data, FOLLOWER_PREFIX, motors)
        self.leader = Arm(model, self.data, LEADER_PREFIX, motors)
        self._pads = (
            _id(model, mujoco.mjtObj.mjOBJ_GEOM, FOLLOWER_PREFIX + "pad_left"),
            _id(model, mujoco.mjtObj.mjOBJ_GEOM, FOLLOWER_PREFIX + "pad_right"),
        )
        self._support = self._support_geoms()
        self._geom_ids: dict[str, int] = {}
        self._addresses: dict[str, tuple[int, int]] = {}
        mujoco.mj_forward(model, self.data)

    @classmethod
    def for_layout(cls, layout: Layout) -> Workcell:
        """Compile ``layout``'s scene."""
        return cls(build_model(layout), layout)

    @property
    def time(self) -> float:
        """Simulation time (s)."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics timestep (s)."""
        return float(self.model.opt.timestep)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps (``n`` ms) with the current commands."""
        mujoco.mj_step(self.model, self.data, nstep=n)

    def forward(self) -> None:
        """Recompute derived quantities after a kinematic change (``mj_forward``)."""
        mujoco.mj_forward(self.model, self.data)

    def kinematics(self) -> None:
        """Recompute positions only (bodies, centres of mass, cameras, lights) from ``qpos``:
        what rendering needs, without contacts or dynamics."""
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def reset(self) -> None:
        """Back to the model's default state (time 0, arms at 0, balls at their defaults)."""
        mujoco.mj_resetData(self.model, self.data)
        for arm in (self.follower, self.leader):
            arm.set_current(np.zeros(len(JOINT_NAMES)))
            arm.set_external_torque(np.zeros(len(JOINT_NAMES)))
        self.forward()

    def ball_names(self) -> tuple[str, ...]:
        """Names of the balls, the one to move first."""
        return self.layout.balls

    def ball(self, name: str = "ball") -> BallPose:
        """Pose and velocity of the ball ``name``."""
        qadr, dadr = self._ball_address(name)
        qpos, qvel = self.data.qpos, self.data.qvel
        return BallPose(
            qpos[qadr : qadr + 3].copy(),
            qpos[qadr + 3 : qadr + 7].copy(),
            qvel[dadr : dadr + 3].copy(),
        )

    def set_ball(self, name: str, pos: NDArray[np.float64]) -> None:
        """Put ball ``name`` at ``pos`` (3,) m, upright and at rest (call :meth:`forward`)."""
        joint = self.model.joint(name)
        qadr, dadr = int(joint.qposadr[0]), int(joint.dofadr[0])
        self.data.qpos[qadr : qadr + 7] = [*np.asarray(pos, dtype=np.float64), 1.0, 0.0, 0.0, 0.0]
        self.data.qvel[dadr : dadr + 6] = 0.0

    def touching(self, geom: str) -> set[str]:
        """Names of the geoms in contact with the geom ``geom`` now."""
        gid = _id(self.model, mujoco.mjtObj.mjOBJ_GEOM, geom)
        names: set[str] = set()
        for contact in self.data.contact[: self.data.ncon]:
            pair = (int(contact.geom1), int(contact.geom2))
            if gid in pair:
                other = pair[1] if pair[0] == gid else pair[0]
                names.add(self.model.geom(other).name)
        return names

    def _ball_address(self, name: str) -> tuple[int, int]:
        """(qpos address, dof address) of ball ``name``'s free joint (looked up once)."""
        address = self._addresses.get(name)
        if address is None:
            joint = self.model.joint(name)
            address = self._addresses[name] = (int(joint.qposadr[0]), int(joint.dofadr[0]))
        return address

    def sim_state(self, ball: str = "ball") -> SimState:
        """The judge's input for ``ball`` now (called every 10 ms on the 1 kHz thread: ids are
        looked up once and the contacts are read as arrays)."""
        gid = self._geom_ids.get(ball)
        if gid is None:
            gid = self._geom_ids[ball] = _id(self.model, mujoco.mjtObj.mjOBJ_GEOM, ball)
        contact = self.data.contact
        g1, g2 = contact.geom1, contact.geom2
        others = set(g2[g1 == gid].tolist()) | set(g1[g2 == gid].tolist())
        pose = self.ball(ball)
        return SimState(
            self.time,
            pose.pos,
            pose.vel,
            self._pads[0] in others,
            self._pads[1] in others,
            bool(others & self._support),
        )

    def check(self) -> None:
        """Raise :class:`SceneError` on NaN state or any MuJoCo warning so far."""
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            raise SceneError(f"non-finite state at t={self.time:.3f} s")
        counts = {
            mujoco.mjtWarning(i).name: int(w.number)
            for i, w in enumerate(self.data.warning)
            if w.number
        }
        if counts:
            raise SceneError(f"MuJoCo warnings at t={self.time:.3f} s: {counts}")

    def _support_geoms(self) -> set[int]:
        names = ["table"] + [
            self.model.geom(i).name
            for i in range(self.model.ngeom)
            if "/rim" in self.model.geom(i).name
        ]
        return {_id(self.model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names}
