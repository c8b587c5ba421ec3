"""The tick's fast paths give the same bits as the plain numpy they replace.

Each rewritten function is checked against the straightforward expression it stood for (the
code before the rewrite, kept here as the reference) on random inputs that include the clip
boundaries, the values just past them, signed zeros, NaN and infinities. Equality is exact:
the same bytes, the same fault reasons.
"""

from __future__ import annotations

import numpy as np
import pytest

from services.controller.control import fastops, law
from services.controller.control.config import ControllerConfig
from services.controller.control.controller import FOLLOWER, LEADER, BilateralController
from services.controller.control.filters import LowPass, PseudoDifferentiator
from services.controller.control.limits import LimitGuard, _first_bad
from services.controller.control.models import FrictionModel, PlanarGravity
from services.controller.control.modes import Mode
from services.controller.control.observers import Observers
from services.controller.robot.executor import ChunkExecutor
from services.simulator.motor import MotorModel
from services.simulator.tasks import make_task

CFG = ControllerConfig()
POSE = np.array([0.1, -0.3, 0.4, 0.6, 0.005])
SPECIAL = (0.0, -0.0, np.nan, np.inf, -np.inf)


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Same shape, dtype and bytes (tells -0.0 from 0.0)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def nasty(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Values of the shape of ``lo``: mostly in range, some on or just past a bound, some
    signed zeros, NaN and infinities."""
    span = hi - lo
    value = rng.uniform(lo - 0.2 * span, hi + 0.2 * span)
    pick = rng.random(lo.shape)
    edges = (lo, hi, np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf), -lo, -hi)
    for k, edge in enumerate(edges):
        value = np.where((pick > 0.6 + 0.04 * k) & (pick <= 0.64 + 0.04 * k), edge, value)
    special = np.asarray(SPECIAL)[rng.integers(0, len(SPECIAL), lo.shape)]
    return np.where(pick > 0.9 if rng.random() < 0.5 else pick > 2.0, special, value)


# -- fastops ------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", [(5,), (2, 5), (3, 5)])
def test_fastops_match_numpy(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(1)
    for _ in range(3000):
        lo = rng.choice([-2.3, -1.0, -0.0, 0.0, -0.01, -np.inf], shape)
        hi = rng.choice([2.3, 0.019, 0.0, -0.0, 1.5, np.inf], shape)
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        value = nasty(rng, np.where(np.isfinite(lo), lo, -5.0), np.where(np.isfinite(hi), hi, 5))
        assert same(fastops.clip(value, lo, hi), np.clip(value, lo, hi))
        assert fastops.in_range(value, lo, hi) == ((value >= lo) & (value <= hi)).all()
        bound = np.abs(hi) if rng.random() < 0.9 else rng.choice([np.nan, -1.0, 0.0], shape)
        expected = ((value >= -bound) & (value <= bound)).all()
        assert fastops.within(value, bound) == expected
        mask = rng.random(shape) < 0.97
        assert fastops.all_true(mask) == mask.all()


# -- limits -------------------------------------------------------------------------------
def _old_clip(name, value, lo, hi, fallback):
    """``_clip_named`` as it was (np.clip, ``.all()``)."""
    if ((value >= lo) & (value <= hi)).all():
        return value, None
    finite = np.isfinite(value)
    if not finite.all():
        i, where = _first_bad(~finite)
        reason = f"{name} of {where} is not finite ({float(value.flat[i])})"
        value = np.where(finite, value, fallback)
    else:
        i, where = _first_bad((value < lo) | (value > hi))
        lo_i, hi_i = (
            np.broadcast_to(lo, value.shape).flat[i],
            np.broadcast_to(hi, value.shape).flat[i],
        )
        reason = (
            f"{name} of {where} out of range: {value.flat[i]:.6g} not in [{lo_i:.6g}, {hi_i:.6g}]"
        )
    return np.clip(value, lo, hi), reason


class OldGuard(LimitGuard):
    """The LimitGuard methods as they were: np.clip, limits negated per call, one check each."""

    def clamp_reference(self, angle, velocity, torque, fallback):
        zero = np.zeros_like(self.velocity_max)
        a, ra = _old_clip("reference angle", angle, self.angle_min, self.angle_max, fallback)
        v, rv = _old_clip(
            "reference velocity", velocity, -self.velocity_max, self.velocity_max, zero
        )
        t, rt = _old_clip("reference torque", torque, -self.torque_max, self.torque_max, zero)
        return a, v, t, ra or rv or rt

    def check_measured(self, angle, velocity):
        lo, hi = self._measured_lo, self._measured_hi
        _, reason = _old_clip("measured angle", angle, lo, hi, angle)
        if reason is not None:
            return reason
        v2 = self._velocity_max2
        return _old_clip("measured velocity", velocity, -v2, v2, velocity)[1]

    def saturate_current(self, current):
        over = ~(np.abs(current) <= self._current_max2)  # NaN counts as over
        if not over.any():
            if self._saturated:
                self._sat_ticks[...] = 0
                self._saturated = False
            return current, None
        finite = np.isfinite(current)
        if not finite.all():
            _, where = _first_bad(~finite)
            out = np.clip(np.where(finite, current, 0.0), -self.current_max, self.current_max)
            return out, f"current of {where} is not finite"
        self._saturated = True
        self._sat_ticks = np.where(over, self._sat_ticks + 1, 0)
        out = np.clip(current, -self.current_max, self.current_max)
        if (self._sat_ticks >= self._sat_ticks_max).any():
            _, where = _first_bad(self._sat_ticks >= self._sat_ticks_max)
            ticks = int(self._sat_ticks.max())
            return out, f"current of {where} saturated for {ticks} ticks"
        return out, None


def test_reference_clamp_and_its_fast_check() -> None:
    rng = np.random.default_rng(2)
    new, old = LimitGuard(CFG), OldGuard(CFG)
    lo = np.stack((new.angle_min, -new.velocity_max, -new.torque_max))
    hi = np.stack((new.angle_max, new.velocity_max, new.torque_max))
    for _ in range(3000):
        ref, fallback = nasty(rng, lo, hi), rng.uniform(-0.5, 0.5, 5)
        rows = tuple(ref)
        got, want = new.clamp_reference(*rows, fallback), old.clamp_reference(*rows, fallback)
        assert all(same(g, w) for g, w in zip(got[:3], want[:3], strict=True))
        assert got[3] == want[3]
        untouched = want[3] is None and all(w is r for w, r in zip(want[:3], rows, strict=True))
        assert new.reference_in_range(ref) == untouched


def test_measured_check_and_current_saturation() -> None:
    rng = np.random.default_rng(3)
    new, old = LimitGuard(CFG), OldGuard(CFG)
    lo, hi = new._measured_lo, new._measured_hi
    for i in range(4000):
        angle, velocity = nasty(rng, lo, hi), nasty(rng, -new._velocity_max2, new._velocity_max2)
        assert new.check_measured(angle, velocity) == old.check_measured(angle, velocity)
        # runs of saturation, long enough to reach the fault, then in range again
        scale = 1.5 if (i // 300) % 2 else 0.5
        current = nasty(rng, -scale * new._current_max2, scale * new._current_max2)
        (got, why), (want, why_old) = new.saturate_current(current), old.saturate_current(current)
        assert same(got, want)
        assert why == why_old
        assert same(new._sat_ticks, old._sat_ticks) and new._saturated == old._saturated


def test_clamp_angle_is_np_clip() -> None:
    rng = np.random.default_rng(4)
    guard = LimitGuard(CFG)
    for _ in range(2000):
        angle = nasty(rng, guard.angle_min, guard.angle_max)
        assert same(guard.clamp_angle(angle), np.clip(angle, guard.angle_min, guard.angle_max))


# -- controller ---------------------------------------------------------------------------
def _controller() -> BilateralController:
    c = BilateralController(CFG, np.stack((POSE, POSE)))
    c.set_mode(Mode.AUTONOMOUS)
    return c


def test_set_leader_state_is_set_leader_reference() -> None:
    rng = np.random.default_rng(5)
    g = LimitGuard(CFG)
    lo = np.stack((g.angle_min, -g.velocity_max, -g.torque_max))
    hi = np.stack((g.angle_max, g.velocity_max, g.torque_max))
    for _ in range(1000):
        new, old = _controller(), _controller()
        state = nasty(rng, lo, hi)
        new.set_leader_state(state)
        old.set_leader_reference(state[0], state[1], state[2])
        assert same(new.reference, old.reference)
        assert (new.mode, new.fault_reason) == (old.mode, old.fault_reason)
    with pytest.raises(ValueError, match="shape"):
        _controller().set_leader_state(np.zeros(5))


@pytest.mark.parametrize("mode", [Mode.AUTONOMOUS, Mode.TELEOP])
def test_acceleration_is_the_law(mode: Mode) -> None:
    """The teleop and autonomous accelerations against the law written out as before."""
    rng = np.random.default_rng(6)
    c = BilateralController(CFG, np.stack((POSE, POSE)))
    c.set_mode(mode)
    gains = (c._kp, c._kd, c._kf)
    angle = np.stack((POSE, POSE))
    for _ in range(300):
        angle += rng.normal(0, 1e-4, (2, 5))
        c.step(angle)
        assert c.mode is mode
        c.reference[...] = rng.normal(0, 0.3, (3, 5))
        vel, tau = c.observers.velocity, c.observers.reaction
        if mode is Mode.TELEOP:
            lead = (np.clip(c.angle[LEADER], c.guard.angle_min, c.guard.angle_max), vel[0], tau[0])
        else:
            lead = tuple(c.reference)
        want = np.empty((2, 5))
        want[LEADER], want[FOLLOWER] = law.bilateral_acceleration(
            *lead, c.angle[FOLLOWER], vel[FOLLOWER], tau[FOLLOWER], gains
        )
        if mode is Mode.AUTONOMOUS:
            ref_a, ref_v, _ = c.reference
            want[LEADER] = law.servo_acceleration(
                ref_a, ref_v, c.angle[LEADER], vel[LEADER], c._hold_kp[0], c._hold_kd[0]
            )
        assert same(c._acceleration(), want)


def test_joint_state_is_the_stacked_rows() -> None:
    c = BilateralController(CFG, np.stack((POSE, POSE)))
    c.step(np.stack((POSE, POSE + 0.01)))
    for arm in (LEADER, FOLLOWER):
        want = np.stack((c.angle[arm], c.velocity[arm], c.torque[arm]))
        assert same(c.joint_state(arm), want)


# -- observers and models -----------------------------------------------------------------
def test_gravity_of_a_pair_is_the_row_by_row_one() -> None:
    rng = np.random.default_rng(7)
    gravity = PlanarGravity(CFG.gravity)
    for _ in range(500):
        angle = rng.uniform(-2.0, 2.0, (2, 5))
        rows = [gravity(angle[i : i + 1])[0] for i in range(2)]  # the general path
        assert same(gravity(angle), np.stack(rows))
        assert same(gravity(angle.tolist()), np.stack(rows))


def test_observer_update_is_the_old_expression() -> None:
    """Against the observers as they were: a differentiator and two low-passes of their own."""
    rng = np.random.default_rng(8)
    gravity, obs, motor = PlanarGravity(CFG.gravity), CFG.observer, CFG.motor
    start = np.stack((POSE, POSE))
    new = Observers(CFG, gravity, start)
    jn, kt = np.tile(motor.inertia, (2, 1)), np.tile(motor.torque_constant, (2, 1))
    gd, gr = np.tile(obs.dob_cutoff, (2, 1)) * jn, np.tile(obs.rfob_cutoff, (2, 1)) * jn
    friction = FrictionModel(CFG.friction, (2, 5))
    vel = PseudoDifferentiator(obs.velocity_cutoff, CFG.dt, start)
    dob = LowPass(obs.dob_cutoff, CFG.dt, np.zeros((2, 5)))
    rest = np.zeros((2, 5))
    rfob = LowPass(obs.rfob_cutoff, CFG.dt, kt * rest - gravity(start) - friction(rest))
    for _ in range(500):
        angle, current = POSE + rng.normal(0, 0.05, (2, 5)), rng.normal(0, 1.0, (2, 5))
        new.update(angle, current)
        v = vel.update(angle)
        tau_m, gdv, grv = kt * current, gd * v, gr * v
        disturbance = dob.update(tau_m + gdv) - gdv
        load = friction(v) + gravity(angle)
        reaction = rfob.update(tau_m - load + grv) - grv
        assert same(new.velocity, v)
        assert same(new.disturbance, disturbance) and same(new.reaction, reaction)


# -- executor -----------------------------------------------------------------------------
def test_ensembled_slots_are_the_tensordot_ones() -> None:
    rng = np.random.default_rng(9)
    executor = ChunkExecutor()
    for k in range(8):  # overlapping chunks: up to 5 predictions a slot
        executor.add_chunk(0.1 * k, 0.01, rng.normal(0, 1, (50, 15)), now=0.1 * k)
    m = executor.config.ensemble_m
    for slot in range(executor._first, executor._last + 1):
        predictions = executor._slots[slot]
        weights = np.exp(-m * np.arange(len(predictions)))
        weights /= weights.sum()
        want = (
            predictions[-1]
            if len(predictions) == 1
            else np.tensordot(weights, np.stack(predictions), axes=1)
        )
        assert same(executor._value(slot), want)


# -- motor --------------------------------------------------------------------------------
def test_motor_saturation_and_torque_are_np_clip() -> None:
    rng = np.random.default_rng(10)
    motors = MotorModel.omx()
    hi = motors.max_current
    for _ in range(2000):
        current = nasty(rng, -hi, hi)
        clipped = np.clip(current, -hi, hi)
        assert same(motors.saturate_current(current), clipped)
        assert same(motors.torque(current), motors.kt * np.clip(clipped, -hi, hi))
        torque = current * motors.kt
        assert same(motors.current(torque), np.clip(torque / motors.kt, -hi, hi))


def test_arm_ctrl_is_the_motor_torque() -> None:
    rng = np.random.default_rng(11)
    cell = make_task("two-target").build_workcell()
    arm = cell.follower
    kt, hi = arm.motors.kt, arm.motors.max_current
    for _ in range(500):
        current = nasty(rng, -1.5 * hi, 1.5 * hi)
        arm.set_current(current)
        clipped = np.clip(current, -hi, hi)
        assert same(arm.commanded_current(), clipped)
        assert same(cell.data.ctrl[arm._act], kt * np.clip(clipped, -hi, hi))
