"""Observers on synthetic signals: filters, RFOB step estimate, DOB load rejection, models."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from ctl_synthetic import SyntheticPlant

from bivla.errors import ConfigError
from services.controller.control import law
from services.controller.control.config import ControllerConfig, MotorConfig
from services.controller.control.filters import LowPass, PseudoDifferentiator
from services.controller.control.models import FrictionModel, NoGravity, PlanarGravity
from services.controller.control.observers import Observers

DT = 0.001


def _no_friction(cfg: ControllerConfig) -> ControllerConfig:
    return replace(cfg, friction=replace(cfg.friction, coulomb=(0.0,) * 5))


def test_lowpass_step_matches_first_order() -> None:
    g = 100.0
    lp = LowPass(g, DT, np.zeros(1))
    out = [float(lp.update(np.ones(1))[0]) for _ in range(200)]
    # backward Euler: y_k = 1 - (1 + gT)^-k; 63% near k = 1/(gT) = 10 samples
    assert out[9] == pytest.approx(1 - 1.1**-10)
    assert 0.60 < out[10] < 0.66
    assert out[-1] == pytest.approx(1.0, abs=1e-6)


def test_pseudo_differentiator_tracks_ramp_and_sine() -> None:
    diff = PseudoDifferentiator(300.0, DT, np.zeros(1))
    t = np.arange(1, 501) * DT
    ramp = [float(diff.update(np.array([2.0 * tk]))[0]) for tk in t]
    assert ramp[-1] == pytest.approx(2.0, rel=1e-6)
    diff.reset(np.zeros(1))
    w = 2 * np.pi * 2.0  # 2 Hz: far below the cut-off, so gain ~1 and lag ~1/g
    sine = np.array([float(diff.update(np.array([np.sin(w * tk)]))[0]) for tk in t])
    expected = w * np.cos(w * (t - 1 / 300.0 - DT / 2))
    assert np.max(np.abs(sine[100:] - expected[100:])) < 0.02 * w


def _rfob_step_run(ticks: int, step_at: int, torque: float) -> np.ndarray:
    cfg = _no_friction(ControllerConfig())
    jn, kt = np.array(cfg.motor.inertia), np.array(cfg.motor.torque_constant)
    plant = SyntheticPlant(jn, kt, np.zeros(5))
    obs = Observers(cfg, NoGravity(), plant.angle)
    current = np.zeros(5)  # the push alone accelerates the arm: the estimate must see through it
    est = np.zeros((ticks, 5))
    for k in range(ticks):
        plant.applied[:] = torque if k >= step_at else 0.0
        plant.step(current)
        obs.update(plant.angle.copy(), current)
        est[k] = obs.reaction
    return est


def test_rfob_estimates_external_torque_step() -> None:
    """A 0.5 N*m push (arm's reaction -0.5): within 2% 40 ms after the step (two poles,
    150 and 300 rad/s: 2% settling ~35 ms), within 0.1% after 100 ms, and not instantaneous."""
    est = _rfob_step_run(ticks=300, step_at=50, torque=0.5)
    assert np.all(np.abs(est[:50]) < 1e-9)  # before the step nothing is seen
    assert np.all(np.abs(est[53]) < 0.25)  # 3 ms after: still below 50% (finite bandwidth)
    assert np.all(np.abs(est[90:] + 0.5) < 0.01)  # 40 ms after: 2% band
    assert np.all(np.abs(est[150:] + 0.5) < 5e-4)
    assert np.all(np.diff(est[50:, 0]) <= 1e-12)  # monotone: no overshoot


def _track(cfg: ControllerConfig, load, use_dob: bool, ticks: int = 3000):
    """Acceleration control of a synthetic arm along a 0.5 Hz sine, with or without the DOB.

    Returns the angle trajectory ``(ticks, 5)`` and the observers."""
    jn, kt = np.array(cfg.motor.inertia), np.array(cfg.motor.torque_constant)
    plant = SyntheticPlant(jn * 1.15, kt, np.zeros(5), load=load)  # law knows only J_n
    obs = Observers(cfg, NoGravity(), plant.angle)
    current, path = np.zeros(5), np.zeros((ticks, 5))
    kp, kd = np.full(5, 400.0), np.full(5, 40.0)
    for k in range(ticks):
        t = (k + 1) * DT
        ref, ref_v = 0.3 * np.sin(np.pi * t), 0.3 * np.pi * np.cos(np.pi * t)
        ref_a = -0.3 * np.pi**2 * np.sin(np.pi * t)
        plant.step(current)
        obs.update(plant.angle.copy(), current)
        acc = ref_a + law.servo_acceleration(ref, ref_v, plant.angle, obs.velocity, kp, kd)
        dis = obs.disturbance if use_dob else 0.0
        current = law.current_reference(acc, dis, jn, kt)
        path[k] = plant.angle
    return path, obs


def _no_load(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.zeros_like(q)


def test_dob_removes_friction_and_gravity_load() -> None:
    """Coulomb 0.1 N*m + viscous + a 0.4 N*m gravity-like load, and a 15% inertia error: with
    the DOB the loaded arm moves within 0.5 mrad of the unloaded one (what is left is the
    friction reversals, which no 300 rad/s observer removes at once); without the DOB the load
    shifts it by more than 5 mrad (load / (J_n Kp) = 0.4 / (0.11 * 400) = 9 mrad)."""
    cfg = ControllerConfig()

    def load(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return 0.1 * np.tanh(v / 0.01) + 0.05 * v + 0.4 * np.cos(q)

    free_dob, _ = _track(cfg, _no_load, use_dob=True)
    loaded_dob, _ = _track(cfg, load, use_dob=True)
    free_raw, _ = _track(cfg, _no_load, use_dob=False)
    loaded_raw, _ = _track(cfg, load, use_dob=False)
    shift_dob = np.max(np.abs(loaded_dob[500:] - free_dob[500:]))
    shift_raw = np.max(np.abs(loaded_raw[500:] - free_raw[500:]))
    assert shift_dob < 5e-4
    assert shift_raw > 5e-3


def test_dob_estimates_a_constant_load() -> None:
    """A constant 0.3 N*m load: the DOB reads it, plus the inertia error 0.15 J_n acc."""
    cfg = ControllerConfig()
    _, obs = _track(cfg, lambda q, v: np.full_like(q, 0.3), use_dob=True, ticks=1500)
    jn = np.array(cfg.motor.inertia)
    acc_max = 0.3 * np.pi**2
    assert np.all(np.abs(obs.disturbance - 0.3) < 0.15 * jn * acc_max + 0.01)


def test_rfob_removes_modelled_friction_and_gravity() -> None:
    """When the plant's load is exactly the nominal friction + gravity model, the DOB sees it
    all and the RFOB sees (almost) nothing: no external torque."""
    cfg = ControllerConfig()
    friction, gravity = FrictionModel(cfg.friction), PlanarGravity(cfg.gravity)
    jn, kt = np.array(cfg.motor.inertia), np.array(cfg.motor.torque_constant)
    plant = SyntheticPlant(jn, kt, np.zeros(5), load=lambda q, v: friction(v) + gravity(q))
    obs = Observers(cfg, gravity, plant.angle)
    current = np.zeros(5)
    kp, kd = np.full(5, 400.0), np.full(5, 40.0)
    for k in range(2000):
        t = k * DT
        ref, ref_v = 0.3 * np.sin(np.pi * t), 0.3 * np.pi * np.cos(np.pi * t)
        plant.step(current)
        obs.update(plant.angle.copy(), current)
        acc = law.servo_acceleration(ref, ref_v, plant.angle, obs.velocity, kp, kd)
        current = law.current_reference(acc, obs.disturbance, jn, kt)
    assert np.max(np.abs(obs.disturbance[1:4])) > 0.2  # the gravity load is there ...
    assert np.max(np.abs(obs.reaction)) < 0.02  # ... and the RFOB removes it


def test_planar_gravity_shapes_and_zero_joints() -> None:
    g = PlanarGravity(ControllerConfig().gravity)
    q = np.random.default_rng(0).uniform(-1, 1, size=(2, 5))
    out = g(q)
    assert out.shape == (2, 5)
    assert np.all(out[:, 0] == 0.0) and np.all(out[:, 4] == 0.0)
    assert np.allclose(out[1], g(q[1]))


def test_config_rejects_bad_values() -> None:
    with pytest.raises(ConfigError, match="inertia"):
        replace(
            ControllerConfig(), motor=MotorConfig(inertia=(0.1, 0.1, 0.1, 0.1, -1.0))
        ).validate()
    with pytest.raises(ConfigError, match="dt"):
        ControllerConfig(dt=0.0).validate()
    with pytest.raises(ConfigError, match="tuple of 5"):
        ControllerConfig().with_motor(current_limit=(1.0, 2.0))
