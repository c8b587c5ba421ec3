"""The OpenGL settings chosen before ``mujoco`` loads (:mod:`services.simulator.gl`)."""

from __future__ import annotations

import os

import pytest

from services.simulator import gl


def test_a_backend_the_user_set_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert gl.configure() == "osmesa"


def test_without_a_choice_egl_or_osmesa_is_set(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("MUJOCO_GL")
    assert gl.configure() in ("egl", "osmesa")
    assert os.environ["MUJOCO_GL"] in ("egl", "osmesa")


def test_software_raster_draws_on_the_calling_thread_unless_told_otherwise(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    gl.configure()
    assert os.environ["LP_NUM_THREADS"] == "0"
    monkeypatch.setenv("LP_NUM_THREADS", "4")
    gl.configure()
    assert os.environ["LP_NUM_THREADS"] == "4"
