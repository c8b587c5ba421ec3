"""Choose MuJoCo's OpenGL backend before ``mujoco`` is imported.

MuJoCo reads ``MUJOCO_GL`` once, at import. Rendering on these CPU machines goes through EGL
(Mesa, device platform; checked to work here). Where no EGL library is installed but OSMesa is,
OSMesa is used instead. A ``MUJOCO_GL`` set by the user is left alone (set ``MUJOCO_GL=osmesa``
by hand where EGL is installed but broken). :mod:`services.simulator` calls :func:`configure` on
import, so any of its modules may import ``mujoco`` afterwards.
"""

from __future__ import annotations

import ctypes.util
import os


def configure() -> str:
    """Set ``MUJOCO_GL`` (``egl``, else ``osmesa`` if only OSMesa exists) unless already set;
    return the backend in use."""
    if "MUJOCO_GL" not in os.environ:
        egl = ctypes.util.find_library("EGL") is not None
        osmesa = ctypes.util.find_library("OSMesa") is not None
        backend = "osmesa" if osmesa and not egl else "egl"
        os.environ["MUJOCO_GL"] = backend
        if backend == "osmesa":
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return os.environ["MUJOCO_GL"]
