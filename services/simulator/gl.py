"""Choose MuJoCo's OpenGL backend: call :func:`configure` before ``mujoco`` is first imported.

MuJoCo reads ``MUJOCO_GL`` once, at ``import mujoco``, and picks its GL context type then.
Importing :mod:`services.simulator` changes nothing; a process that renders calls
:func:`configure` first. ``bivla`` calls it for every command before it loads any command module
(the ``bivla.process_setup`` entry point, see :mod:`bivla.cli.plugins`). The processes started
without ``bivla`` call it in their mains: the evaluation worker, the camera streamer, the
services' ``python -m`` mains that render, and gymnasium's entry point
(:mod:`services.controller.robot.gym_entry`); the rendering commands' functions call it too.
Child processes inherit the choice through the environment.
:class:`~services.simulator.cameras.Cameras` calls it again (for ``LP_NUM_THREADS``, read when
Mesa creates its first context) and names the backend MuJoCo actually loaded when a renderer
cannot be made.

Rendering on these CPU machines goes through EGL (Mesa, device platform). Where no EGL library
is installed but OSMesa is, OSMesa is used instead. A ``MUJOCO_GL`` set by the user is left
alone (set ``MUJOCO_GL=osmesa`` by hand where EGL is installed but broken).

Mesa's software rasteriser (llvmpipe) is told to draw on the calling thread
(``LP_NUM_THREADS=0``) unless the user set it: for the project's small frames its raster threads
cost more in hand-offs than they gain (``bivla sim check --json``; figures in the simulator's
README). A GPU's EGL driver ignores the variable.
"""

from __future__ import annotations

import ctypes.util
import os
import sys


def configure() -> str:
    """Set ``MUJOCO_GL`` (``egl``, else ``osmesa`` if only OSMesa exists) unless already set;
    return the backend in use. Also defaults ``LP_NUM_THREADS`` to 0 (see the module doc).

    Idempotent; it takes effect for ``mujoco`` only if called before ``import mujoco``.
    """
    os.environ.setdefault("LP_NUM_THREADS", "0")
    if "MUJOCO_GL" not in os.environ:
        egl = ctypes.util.find_library("EGL") is not None
        osmesa = ctypes.util.find_library("OSMesa") is not None
        backend = "osmesa" if osmesa and not egl else "egl"
        os.environ["MUJOCO_GL"] = backend
        if backend == "osmesa":
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return os.environ["MUJOCO_GL"]


def loaded_backend() -> str | None:
    """The GL backend the imported ``mujoco`` renders with (``egl``, ``osmesa``, ``glfw``, ...),
    or ``None`` before ``mujoco`` is imported or when it has none."""
    mujoco = sys.modules.get("mujoco")
    context = getattr(mujoco, "GLContext", None)
    module = getattr(context, "__module__", "")
    return module.removeprefix("mujoco.") if module.count(".") == 1 else None
