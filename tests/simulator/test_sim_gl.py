"""The OpenGL settings chosen before ``mujoco`` loads (:mod:`services.simulator.gl`)."""

from __future__ import annotations

import os
import subprocess
import sys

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


def test_importing_the_simulator_changes_no_environment_variable() -> None:
    """Only :func:`gl.configure` sets ``MUJOCO_GL``; importing the package (and its modules that
    import mujoco) leaves ``os.environ`` as it was. In a fresh process without the variables."""
    code = (
        "import os, sys; before = dict(os.environ); import services.simulator; "
        "import services.simulator.workcell, services.simulator.cameras, services.simulator.tasks; "
        "keys = {*before, *os.environ}; "
        "changed = sorted(k for k in keys if before.get(k) != os.environ.get(k)); "
        "print(changed); sys.exit(1 if changed else 0)"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "LP_NUM_THREADS")}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.returncode == 0, (done.stdout, done.stderr)


def test_mujoco_renders_with_the_backend_configured_before_its_import(tmp_path) -> None:
    """The order matters: :func:`gl.configure` then ``import mujoco`` renders headless; the
    renderer names mujoco's backend when it was imported first without a choice."""
    code = (
        "import sys\n"
        "from services.simulator import gl\n"
        "if sys.argv[1] == 'first': gl.configure()\n"
        "from services.simulator.cameras import Cameras\n"
        "from services.simulator.errors import RenderError\n"
        "from services.simulator.tasks import make_task\n"
        "try:\n"
        "    with Cameras(make_task('two-target').build_workcell(), (24, 32)) as cams:\n"
        "        print(gl.loaded_backend(), cams.render('overhead').shape)\n"
        "except RenderError as exc:\n"
        "    print(exc)\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    runs = {
        order: subprocess.run(
            [sys.executable, "-c", code, order], env=env, capture_output=True, text=True, timeout=60
        )
        for order in ("first", "late")
    }
    assert runs["first"].stdout.split()[-4:] in (
        ["egl", "(24,", "32,", "3)"],
        ["osmesa", "(24,", "32,", "3)"],
    ), runs["first"]
    assert "configure() before it" in runs["late"].stdout, runs["late"]
