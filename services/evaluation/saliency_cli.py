"""``bivla saliency``: which image regions a policy's chunk of a scene depends on, under each
instruction: the first chunk, or the one ``--at`` S sim s in (the policy driving until then).
The scene is reset as an evaluation trial would (lockstep robot, this process); each patch of
each camera image is occluded in turn and the chunk predicted again
(services/evaluation/saliency.py). Writes one PNG per instruction and camera (the policy's
image with the map over it, one colour scale for all) and saliency.json, and prints the peak
of each map and its value at every ball (Three-ball: does the policy look at a distractor?)."""

from __future__ import annotations

import argparse
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bivla.errors import BivlaError
from services.simulator import gl


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "saliency", help="occlusion maps: which image regions the policy's chunk depends on",
        description=__doc__,
    )  # fmt: skip
    p.add_argument("--policy", type=Path, required=True, help="checkpoint folder")
    p.add_argument("--task", required=True, help="two-target, two-source or three-ball")
    p.add_argument("--condition", required=True, help="up or down (the scene)")
    p.add_argument("--seed", type=int, default=0, help="scene seed")
    p.add_argument("--instruction", action="append", default=None, metavar="TEXT",
                   help="an instruction to map under (repeat; default: each of the task's; "
                   "Bi-ACT: none)")  # fmt: skip
    p.add_argument("--at", type=float, default=0.0, metavar="S",
                   help="sim s into the episode, the policy driving under the scene's own "
                   "instruction until then (default 0: the first chunk)")  # fmt: skip
    p.add_argument("--patch", type=int, default=16, help="occluding patch side, px (default 16)")
    p.add_argument("--stride", type=int, default=8, help="step between patches, px (default 8)")
    p.add_argument("--out", type=Path, required=True, help="folder for the PNGs and saliency.json")
    p.set_defaults(func=run)


def scene_inputs(
    policy: Any, task: str, condition: str, seed: int, at_s: float = 0.0
) -> tuple[Any, dict]:
    """The observation ``at_s`` sim s into the episode (0: as reset; later, the policy has
    driven until then), and each ball's pixel then in each of the policy's cameras (``None``:
    out of view)."""
    from services.evaluation.trials.results import TrialSpec
    from services.evaluation.trials.trial import TrialRunner
    from services.simulator.cameras import project

    runner = TrialRunner(policy, task)
    try:
        spec = TrialSpec(condition, seed, runner.task.instruction(condition))
        observation = runner.observe_at(spec, at_s)
        workcell = runner.robot.scene.workcell
        width, height = policy.config.image_size
        balls = {
            camera: {n: _inside(project(workcell, camera, workcell.ball(n).pos, (height, width)),
                                width, height) for n in workcell.ball_names()}
            for camera in policy.config.cameras
        }  # fmt: skip
        return observation, balls
    finally:
        runner.close()


def _inside(where: tuple[float, float] | None, width: int, height: int) -> Any:
    if where is None or not (0 <= where[0] < width and 0 <= where[1] < height):
        return None
    return [round(where[0], 1), round(where[1], 1)]


def instructions(policy: Any, task: str, given: list[str] | None) -> dict[str, Any]:
    """Instruction text -> its embedding by the policy's encoder (``{"": None}`` for Bi-ACT)."""
    from services.evaluation.trials.instructions import embed
    from services.simulator.tasks import make_task

    if policy.encoder is None:
        return {"": None}
    scene_task = make_task(task)
    texts = given or [scene_task.instruction(c) for c in scene_task.conditions]
    return {text: embed(policy.encoder, text) for text in dict.fromkeys(texts)}


@dataclass(frozen=True)
class SaliencyJob:
    """What ``bivla saliency`` maps (its flags, typed): the checkpoint ``policy``, the scene
    (``task``, ``condition``, ``seed``), the moment ``at_s`` (sim s), the patches (px), the
    instructions (``None``: the task's) and the output folder ``out``."""

    policy: Path
    task: str
    condition: str
    seed: int = 0
    at_s: float = 0.0
    patch: int = 16
    stride: int = 8
    instructions: tuple[str, ...] | None = None
    out: Path = Path("saliency")


def saliency(job: SaliencyJob) -> dict[str, Any]:
    """Compute every map and write the PNGs; the JSON report.

    Raises:
        bivla.errors.BivlaError: an unreadable checkpoint, an unknown task or condition, a
            patch larger than the image, or an episode that ended before ``at_s``.
    """
    gl.configure()  # before anything imports mujoco, which reads MUJOCO_GL then
    import numpy as np

    from services.evaluation.saliency import ball_effects, occlusion_map, summary_line
    from services.policy.inference import Policy

    policy = Policy.load(job.policy)
    observation, balls = scene_inputs(policy, job.task, job.condition, job.seed, job.at_s)
    state, images, _ = policy.prepare(observation)
    given = list(job.instructions) if job.instructions else None
    maps, report = {}, []
    for text, embedding in instructions(policy, job.task, given).items():
        vector = None if embedding is None else np.asarray(embedding, dtype=np.float32)
        for index, camera in enumerate(policy.config.cameras):
            occlusion = occlusion_map(policy.runtime.run, state, images, vector, index,
                                      job.patch, job.stride)  # fmt: skip
            maps[text, camera] = occlusion
            at = ball_effects(occlusion, {n: None if p is None else tuple(p)
                                          for n, p in balls[camera].items()})  # fmt: skip
            effect, x, y = occlusion.peak()
            report.append({"instruction": text, "camera": camera,
                           "line": summary_line(camera, occlusion, at),
                           "peak": {"effect": round(effect, 4), "x": x, "y": y}, "balls": at,
                           "effect": np.round(occlusion.effect, 4).tolist(),
                           "xs": list(occlusion.xs), "ys": list(occlusion.ys)})  # fmt: skip
    _write_pngs(job.out, images, maps, list(policy.config.cameras))
    return {"policy": str(job.policy), "task": job.task, "condition": job.condition,
            "seed": job.seed, "at_s": observation.time, "patch": job.patch, "stride": job.stride,
            "runtime": policy.runtime.name, "ball_pixels": balls, "maps": report}  # fmt: skip


def _write_pngs(out: Path, images: Any, maps: dict, cameras: list[str]) -> None:
    import cv2

    from services.evaluation.saliency import overlay

    out.mkdir(parents=True, exist_ok=True)
    scale = max(m.effect.max() for m in maps.values())  # one scale: maps compare
    for (text, camera), occlusion in maps.items():
        slug = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "no-instruction"
        image = overlay(images[cameras.index(camera)], occlusion, scale)
        cv2.imwrite(str(out / f"{slug}-{camera}.png"), image)


def run(args: argparse.Namespace) -> int:
    if args.patch < 1 or args.stride < 1:
        print(f"bivla saliency: --patch and --stride must be >= 1, got {args.patch} and "
              f"{args.stride}", file=sys.stderr)  # fmt: skip
        return 2
    job = SaliencyJob(args.policy, args.task, args.condition, args.seed, args.at, args.patch,
                      args.stride, tuple(args.instruction or ()) or None, args.out)  # fmt: skip
    try:
        report = saliency(job)
    except BivlaError as exc:
        print(f"bivla saliency: {exc}", file=sys.stderr)
        return 1
    (args.out / "saliency.json").write_text(json.dumps(report, indent=1) + "\n")
    for entry in report["maps"]:
        print(f"{entry['instruction'] or 'no instruction'!r} {entry['line']}")
    print(f"effect: mean change of the chunk's joint angles (normalised) when a "
          f"{args.patch} px patch is occluded; PNGs and saliency.json in {args.out}")  # fmt: skip
    return 0
