"""The bilateral controller of one leader/follower pair: observers + mode + law + limits.

Pure logic (numpy only): the same object drives the MuJoCo workcell or a real pair of arms.
Call :meth:`BilateralController.step` once per period with both arms' encoder angles; it returns
the saturated current commands to apply until the next call. Arrays are ``(2, 5)`` with the
leader in row 0 and the follower in row 1 (:data:`LEADER`, :data:`FOLLOWER`), joints in
:data:`bivla.joints.JOINT_NAMES` order; angles rad (gripper m), velocities rad/s, torques N*m
(gripper N), currents A. Torques are the RFOB reaction torques (what the arm exerts on its
surroundings), so a hand pushing the leader forward reads negative.

Per mode, the acceleration references are:

* ``hold``: each arm servoes to the pose it had when ``hold`` began (gravity compensated by DOB).
* ``teleop``: the 4-channel law between the measured leader and follower.
* ``autonomous``: the law between an external leader reference (angle, velocity, torque, set by
  :meth:`set_leader_reference`) and the follower; the physical leader servoes to the reference.
* ``fault``: both arms brake (``-fault_kd * velocity``) with gravity still compensated.
"""

from __future__ import annotations

import numpy as np

from bivla.joints import N_JOINTS
from services.controller.control import law
from services.controller.control.config import ControllerConfig
from services.controller.control.filters import FloatArray
from services.controller.control.limits import LimitGuard
from services.controller.control.models import GravityModel, PlanarGravity
from services.controller.control.modes import Mode, ModeMachine
from services.controller.control.observers import Observers
from services.controller.errors import ControllerError

LEADER, FOLLOWER = 0, 1


def _vec(values: tuple[float, ...]) -> FloatArray:
    return np.asarray(values, dtype=np.float64)


def _pair(values: tuple[float, ...]) -> FloatArray:
    """A per-joint vector repeated for both arms ``(2, 5)``: same-shape numpy ops are ~5x
    cheaper than broadcasting on arrays this small."""
    return np.tile(_vec(values), (2, 1))


class BilateralController:
    """4-channel bilateral control of a leader/follower pair at a fixed period.

    Args:
        config: gains, cut-offs, nominal model and limits (validated here).
        angle: initial encoder angles ``(2, 5)``; both arms are assumed at rest.
        gravity: nominal gravity model for the RFOB; default the planar model of the config.
    """

    def __init__(
        self, config: ControllerConfig, angle: FloatArray, gravity: GravityModel | None = None
    ) -> None:
        self.config = config.validate()
        self._gravity = gravity if gravity is not None else PlanarGravity(config.gravity)
        g, m = config.gains, config.motor
        self._kp, self._kd, self._kf = _vec(g.kp), _vec(g.kd), _vec(g.kf)
        self._hold_kp, self._hold_kd = _pair(g.hold_kp), _pair(g.hold_kd)
        self._fault_kd, self._acc_max = _pair(g.fault_kd), _pair(g.acc_limit)
        self._acc_min = -self._acc_max  # negated once (exact), not every tick
        self._jn, self._kt = _pair(m.inertia), _pair(m.torque_constant)
        self.guard = LimitGuard(config)
        self.modes = ModeMachine()
        self.angle: FloatArray = np.array(angle, dtype=np.float64).reshape(2, N_JOINTS)
        self.observers = Observers(config, self._gravity, self.angle)
        self.current: FloatArray = np.zeros((2, N_JOINTS))
        self.acceleration: FloatArray = np.zeros((2, N_JOINTS))
        self.hold_pose: FloatArray = self.angle.copy()
        self.reference: FloatArray = np.zeros((3, N_JOINTS))
        self._bilateral_out: FloatArray = np.empty((2, N_JOINTS))
        self._gains = (self._kp, self._kd, self._kf)
        self._views()
        self.ticks = 0
        self.reset(self.angle)

    def _views(self) -> None:
        """Per-arm rows of the state arrays, made once: the arrays are updated in place and
        never rebound, so the views stay current (a tick would otherwise make a dozen)."""
        obs = self.observers
        self._angle_l, self._angle_f = self.angle
        self._vel_l, self._vel_f = obs.velocity
        self._tau_l, self._tau_f = obs.reaction
        self._ref_rows = tuple(self.reference)
        self._hold_kp_l, self._hold_kd_l = self._hold_kp[LEADER], self._hold_kd[LEADER]

    # -- state ---------------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        return self.modes.mode

    @property
    def fault_reason(self) -> str | None:
        return self.modes.fault_reason

    @property
    def velocity(self) -> FloatArray:
        """Pseudo-differentiated velocities ``(2, 5)``, rad/s."""
        return self.observers.velocity

    @property
    def torque(self) -> FloatArray:
        """RFOB reaction torques ``(2, 5)``, N*m."""
        return self.observers.reaction

    @property
    def disturbance(self) -> FloatArray:
        """DOB disturbance estimates ``(2, 5)``, N*m."""
        return self.observers.disturbance

    def joint_state(self, arm: int) -> FloatArray:
        """``(3, 5)`` rows angle, velocity, torque of ``arm`` (:data:`LEADER` or FOLLOWER).

        In ``autonomous`` mode the leader's state is the external reference that drives the law.
        """
        if arm == LEADER and self.mode is Mode.AUTONOMOUS:
            return self.reference.copy()
        # np.array of the rows, not np.stack: the same (3, 5) copy at a third of the cost
        return np.array((self.angle[arm], self.velocity[arm], self.torque[arm]))

    # -- commands ------------------------------------------------------------------------
    def reset(self, angle: FloatArray) -> None:
        """Restart at rest at ``angle`` ``(2, 5)`` in ``hold`` (clears a fault)."""
        self.angle[...] = np.asarray(angle, dtype=np.float64).reshape(2, N_JOINTS)
        self.current[...] = self._gravity(self.angle) / self._kt
        self.current[...] = np.clip(self.current, -self.guard.current_max, self.guard.current_max)
        self.observers.reset(self.angle, self.current)
        self.acceleration[...] = 0.0
        self.guard.reset()
        self.modes.reset_fault()
        self.modes.request(Mode.HOLD)
        self._enter(Mode.HOLD)

    def set_mode(self, mode: Mode | str) -> None:
        """Request a mode change (see :mod:`services.controller.control.modes` for the table)."""
        if self.modes.request(mode):
            self._enter(self.modes.mode)

    def fault(self, reason: str) -> None:
        """Latch ``fault`` (an e-stop or an outside check); the first reason is kept."""
        self.modes.fault(reason)

    def reset_fault(self) -> None:
        """Leave ``fault`` for ``hold`` at the present pose.

        Raises :class:`ControllerError` while the last encoder reading is not finite.
        """
        if self.mode is Mode.FAULT:
            if not np.isfinite(self.angle).all():
                raise ControllerError("cannot leave fault: the last encoder angles are not finite")
            state = (self.velocity, self.disturbance, self.torque)
            if not all(np.isfinite(a).all() for a in state):
                self.observers.reset(self.angle, self.current)  # a NaN poisoned the filters
            self.modes.reset_fault()
            self.guard.reset()
            self._enter(Mode.HOLD)

    def set_leader_reference(
        self, angle: FloatArray, velocity: FloatArray, torque: FloatArray
    ) -> None:
        """Set the leader values used in ``autonomous`` mode, each ``(5,)`` (rad, rad/s, N*m).

        Non-finite or out-of-range values are clamped and latch ``fault`` with the reason.
        """
        a, v, t, reason = self.guard.clamp_reference(
            np.asarray(angle, dtype=np.float64),
            np.asarray(velocity, dtype=np.float64),
            np.asarray(torque, dtype=np.float64),
            self.angle[FOLLOWER],
        )
        self.reference[0], self.reference[1], self.reference[2] = a, v, t
        if reason is not None:
            self.modes.fault(reason)

    def set_leader_state(self, state: FloatArray) -> None:
        """:meth:`set_leader_reference` of the rows of ``state`` ``(3, 5)`` (angle, velocity,
        torque), with one range check for the three when all are in range (every tick)."""
        state = np.asarray(state, dtype=np.float64)
        if state.shape != self.reference.shape:
            raise ValueError(f"leader state of shape {state.shape}: expected (3, {N_JOINTS})")
        if self.guard.reference_in_range(state):
            self.reference[...] = state
            return
        self.set_leader_reference(state[0], state[1], state[2])

    def _enter(self, mode: Mode) -> None:
        if mode is Mode.HOLD:
            self.hold_pose[...] = self.angle
        elif mode is Mode.AUTONOMOUS:
            self.reference[0] = self.angle[FOLLOWER]
            self.reference[1:] = 0.0

    # -- the tick ------------------------------------------------------------------------
    def step(self, angle: FloatArray) -> FloatArray:
        """One control period: new encoder angles ``(2, 5)`` -> current commands ``(2, 5)``, A.

        The returned array is the controller's own; copy it to keep it past the next step.
        """
        self.angle[...] = angle
        self.observers.update(self.angle, self.current)
        reason = self.guard.check_measured(self.angle, self.observers.velocity)
        if reason is not None:
            self.modes.fault(reason)
        acc = self.acceleration
        np.minimum(self._acceleration(), self._acc_max, out=acc)
        np.maximum(acc, self._acc_min, out=acc)  # NaN passes: saturate_current catches it
        i_ref = law.current_reference(acc, self.observers.disturbance, self._jn, self._kt)
        current, reason = self.guard.saturate_current(i_ref)
        if reason is not None:
            self.modes.fault(reason)
        self.current[...] = current
        self.ticks += 1
        return self.current

    def _acceleration(self) -> FloatArray:
        """The acceleration references ``(2, 5)`` of the mode; the teleop and autonomous ones
        are written into a buffer of the controller, valid until the next call (``step``
        consumes it at once)."""
        mode = self.modes.mode
        if mode is Mode.AUTONOMOUS:
            ref_a, ref_v, ref_t = self._ref_rows
            acc = self._bilateral_out
            acc[FOLLOWER] = law.follower_acceleration(
                ref_a, ref_v, ref_t, self._angle_f, self._vel_f, self._tau_f, self._gains
            )
            acc[LEADER] = law.servo_acceleration(
                ref_a, ref_v, self._angle_l, self._vel_l, self._hold_kp_l, self._hold_kd_l
            )
            return acc
        if mode is Mode.TELEOP:
            acc = self._bilateral_out
            acc[LEADER], acc[FOLLOWER] = law.bilateral_acceleration(
                self.guard.clamp_angle(self._angle_l),
                self._vel_l,
                self._tau_l,
                self._angle_f,
                self._vel_f,
                self._tau_f,
                self._gains,
            )
            return acc
        vel = self.observers.velocity
        if mode is Mode.HOLD:
            return law.servo_acceleration(
                self.hold_pose, 0.0, self.angle, vel, self._hold_kp, self._hold_kd
            )
        return law.damping_acceleration(np.nan_to_num(vel), self._fault_kd)
