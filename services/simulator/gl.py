"""Choose MuJoCo's OpenGL backend before ``mujoco`` is imported.

MuJoCo reads ``MUJOCO_GL`` once, at import. Rendering on these CPU machines goes through EGL
(Mesa, device platform; checked to work here). Where no EGL library is installed but OSMesa is,
OSMesa is used instead. A ``MUJOCO_GL`` set by the user is left alone (set ``MUJOCO_GL=osmesa``
by hand where EGL is installed but broken). :mod:`services.simulator` calls :func:`configure` on
import, so any of its modules may import ``mujoco`` afterwards.

Mesa's software rasteriser (llvmpipe) is told to draw on the calling thread
(``LP_NUM_THREADS=0``) unless the user set it: for the project's small frames its raster threads
cost more in hand-offs than they gain. `bivla sim check --json` on the 2-core VM, twice each,
against ``LP_NUM_THREADS=2`` (Mesa's own choice there): a 128x96 camera 1.4-1.6 ms instead of
2.8-3.6 ms, both cameras at 100 Hz 3.7x realtime instead of 1.6-1.9x. A GPU's EGL driver
ignores the variable.
"""

from __future__ import annotations

import ctypes.util
import os


def configure() -> str:
    """Set ``MUJOCO_GL`` (``egl``, else ``osmesa`` if only OSMesa exists) unless already set;
    return the backend in use. Also defaults ``LP_NUM_THREADS`` to 0 (see the module doc)."""
    os.environ.setdefault("LP_NUM_THREADS", "0")
    if "MUJOCO_GL" not in os.environ:
        egl = ctypes.util.find_library("EGL") is not None
        osmesa = ctypes.util.find_library("OSMesa") is not None
        backend = "osmesa" if osmesa and not egl else "egl"
        os.environ["MUJOCO_GL"] = backend
        if backend == "osmesa":
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return os.environ["MUJOCO_GL"]
