"""Offscreen rendering of the workcell cameras (``overhead``, ``gripper``) to RGB arrays.

Uses the scene's ``<visual><quality shadowsize="0" offsamples="0"/>`` (no shadow map, no
multisampling), which makes CPU rendering ~80x faster (DESIGN section 7). The OpenGL backend is
the one ``mujoco`` loaded at import: call :func:`services.simulator.gl.configure` before that.
"""

from __future__ import annotations

from types import TracebackType
from typing import Final

import mujoco
import numpy as np
from numpy.typing import NDArray

from services.simulator import gl
from services.simulator.assets import FOLLOWER_PREFIX
from services.simulator.errors import RenderError, UnknownNameError
from services.simulator.workcell import Workcell

CAMERAS: Final = {"overhead": "overhead", "gripper": FOLLOWER_PREFIX + "gripper"}
"""Camera role -> MuJoCo camera name."""
NATIVE_SIZE: Final = (360, 640)
"""Native image size (height, width) in pixels."""


def project(
    workcell: Workcell, camera: str, point: NDArray[np.float64], size: tuple[int, int]
) -> tuple[float, float] | None:
    """Where world ``point`` (3,) m lies in camera role ``camera``'s image of ``size``
    (height, width) px: ``(x, y)`` px from the top-left corner (x right, y down, as the images
    :class:`Cameras` renders), or ``None`` when it is behind the camera. Uses the camera's pose
    in ``workcell.data``, so the kinematics must be current.

    Raises:
        UnknownNameError: not a camera role.
    """
    if camera not in CAMERAS:
        raise UnknownNameError(f"unknown camera {camera!r}; known: {sorted(CAMERAS)}")
    name = CAMERAS[camera]
    pose = workcell.data.camera(name)
    # MuJoCo cameras look down their -z axis, x right and y up in the image
    local = pose.xmat.reshape(3, 3).T @ (np.asarray(point, dtype=np.float64) - pose.xpos)
    if local[2] >= 0:
        return None
    height, width = size
    focal = 0.5 * height / np.tan(np.radians(workcell.model.camera(name).fovy[0]) / 2)
    return (
        float(width / 2 + focal * local[0] / -local[2]),
        float(height / 2 - focal * local[1] / -local[2]),
    )


class Cameras:
    """Renders the workcell's cameras at ``size`` (height, width) px; use as a context manager
    (or call :meth:`close`) to free the GL context."""

    def __init__(self, workcell: Workcell, size: tuple[int, int] = NATIVE_SIZE) -> None:
        self.workcell = workcell
        self.size = size
        height, width = size
        model = workcell.model
        model.vis.global_.offheight = max(model.vis.global_.offheight, height)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
        for role, name in CAMERAS.items():
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name) < 0:
                raise UnknownNameError(f"camera {role!r} ({name!r}) is not in the model")
        # One renderer (scene + GL context) per camera, so a camera's scene can be taken now
        # and drawn later (see :meth:`update` and :meth:`draw`).
        self._renderers: dict[str, mujoco.Renderer] = {}
        gl.configure()  # LP_NUM_THREADS is read when Mesa makes its first context: now
        try:
            for role in CAMERAS:
                self._renderers[role] = mujoco.Renderer(model, height=height, width=width)
        except (mujoco.FatalError, RuntimeError, OSError, ImportError, AttributeError) as exc:
            self.close()
            raise RenderError(
                f"cannot create a {width}x{height} offscreen renderer with mujoco's "
                f"{gl.loaded_backend()} backend ({exc}); MUJOCO_GL is read at `import mujoco`: "
                "call services.simulator.gl.configure() before it, or set MUJOCO_GL=egl or osmesa"
            ) from exc

    def render(self, camera: str) -> NDArray[np.uint8]:
        """(H, W, 3) uint8 RGB image of camera role ``camera`` (``overhead`` or ``gripper``)."""
        self.update(camera)
        return self.draw(camera)

    def update(self, camera: str) -> None:
        """Take camera ``camera``'s view of the present sim state (cheap: no pixels yet)."""
        if camera not in CAMERAS:
            raise UnknownNameError(f"unknown camera {camera!r}; known: {sorted(CAMERAS)}")
        self._renderers[camera].update_scene(self.workcell.data, camera=CAMERAS[camera])

    def draw(self, camera: str) -> NDArray[np.uint8]:
        """(H, W, 3) uint8 RGB image of the view last taken by :meth:`update` (the costly part:
        the same pixels as rendering at the time of the update)."""
        if camera not in CAMERAS:
            raise UnknownNameError(f"unknown camera {camera!r}; known: {sorted(CAMERAS)}")
        return self._renderers[camera].render().copy()

    def render_all(self) -> dict[str, NDArray[np.uint8]]:
        """Every camera role -> (H, W, 3) uint8 RGB image."""
        return {role: self.render(role) for role in CAMERAS}

    def close(self) -> None:
        """Free the renderers' GL contexts."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __enter__(self) -> Cameras:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
