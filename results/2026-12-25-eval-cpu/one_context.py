"""Drawing both cameras (224x126, as an evaluation does) with today's two renderers, one GL
context each, against one context that draws both into one framebuffer side by side and reads
the pixels back once. Prints the median ms per pair of frames of each, twice, interleaved, and
checks that both give the same pixels.

Run from the repository root: .venv/bin/python results/2026-12-25-eval-cpu/one_context.py
"""

from services.simulator import gl

gl.configure()  # before mujoco is imported

import time  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from services.simulator.cameras import CAMERAS, Cameras  # noqa: E402
from services.simulator.tasks import make_task  # noqa: E402
from services.simulator.workcell import Workcell  # noqa: E402

HEIGHT, WIDTH, REPEATS = 126, 224, 300


def median_ms(draw) -> float:
    spent = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        draw()
        spent.append(time.perf_counter() - start)
    return round(1e3 * float(np.median(spent)), 3)


def main() -> None:
    task = make_task("two-target")
    cell = Workcell.for_layout(task.layout)
    task.reset(cell, "up", 0)
    model, data = cell.model, cell.data
    cameras = Cameras(cell, (HEIGHT, WIDTH))

    def two_contexts() -> None:
        for role in CAMERAS:
            cameras.render(role)

    model.vis.global_.offwidth = max(model.vis.global_.offwidth, 2 * WIDTH)
    context = mujoco.GLContext(2 * WIDTH, HEIGHT)
    context.make_current()
    rcontext = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
    mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, rcontext)
    scenes = {role: mujoco.MjvScene(model, maxgeom=10000) for role in CAMERAS}
    option, perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
    views = {}
    for role, name in CAMERAS.items():
        views[role] = mujoco.MjvCamera()
        views[role].type = mujoco.mjtCamera.mjCAMERA_FIXED
        views[role].fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    pixels = np.empty((HEIGHT, 2 * WIDTH, 3), np.uint8)

    def one_context() -> None:
        context.make_current()
        for i, role in enumerate(CAMERAS):
            mujoco.mjv_updateScene(model, data, option, perturb, views[role],
                                   mujoco.mjtCatBit.mjCAT_ALL, scenes[role])  # fmt: skip
            mujoco.mjr_render(mujoco.MjrRect(i * WIDTH, 0, WIDTH, HEIGHT), scenes[role], rcontext)
        mujoco.mjr_readPixels(pixels, None, mujoco.MjrRect(0, 0, 2 * WIDTH, HEIGHT), rcontext)

    for _ in range(2):
        print(f"two contexts: {median_ms(two_contexts)} ms a pair; "
              f"one context, one read: {median_ms(one_context)} ms a pair")  # fmt: skip
    reference = {role: cameras.render(role) for role in CAMERAS}
    one_context()
    image = np.flipud(pixels)
    for i, role in enumerate(CAMERAS):
        diff = np.abs(image[:, i * WIDTH:(i + 1) * WIDTH].astype(int) - reference[role]).max()
        print(f"{role}: max pixel difference {diff}")


if __name__ == "__main__":
    main()
