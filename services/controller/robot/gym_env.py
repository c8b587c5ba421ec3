"""The tasks as Gymnasium environments: the same workcell, bilateral controller and judge as the
robot service, stepped at the policy's 100 Hz.

* action ``(15,)`` float32: the leader reference, rows angle (rad; m), velocity (rad/s; m/s),
  torque (N*m; N) of joint1..joint4, gripper (``bivla.joints.STATE_NAMES`` order), as a chunk
  row of the policy. One step runs 10 control ticks (1 kHz) with the reference moving linearly
  from the previous action to this one, as the robot's chunk executor interpolates 100 Hz rows.
  Out-of-range values are clamped by the controller's limits, which also fault the episode.
* observation (LeRobot's keys): ``observation.state`` ``(15,)`` float32, the follower's angle,
  velocity, torque in the same order; ``observation.images.overhead`` and ``.gripper``
  ``(126, 224, 3)`` uint8 RGB (the robot's camera settings, ``BIVLA_ROBOT_CAMERA_*``), passed
  through the robot's own frame encoding (JPEG, quality 90), so a policy sees the pixels it sees
  over the network; ``task``: the condition's instruction.
* reward 1.0 on the step the judge scores a success, else 0; ``terminated`` when the judge ends
  the trial (success, dropped, timeout) or the controller faults; ``info``: ``phases`` (phase
  -> episode s), ``outcome``, ``is_success``, ``fault``.

Registered by :mod:`bivla.gym` as ``bivla/TwoTarget-v0``, ``bivla/TwoSource-v0`` and
``bivla/ThreeBall-v0``; ``options={"condition": "down"}`` at reset picks the other condition.
"""

from __future__ import annotations

import string
from typing import Any, Final

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from bivla.joints import N_JOINTS, STATE_DIM
from bivla.messages import FrameEncoding
from bivla.messages.robot import MAX_STATE_ABS
from services.controller.control.controller import FOLLOWER
from services.controller.control.modes import Mode
from services.controller.robot.core import SETTLE_TICKS
from services.controller.robot.settings import RobotSettings
from services.controller.runtime.looptimer import ClockMode, LoopTimer
from services.controller.sim.frames import FrameSettings, encode_frame
from services.controller.sim.scene import Scene, load_scene

TICKS_PER_STEP: Final = 10
"""Control ticks (1 ms) per environment step (10 ms, the policy's row period)."""
TEXT_CHARS: Final = string.ascii_letters + string.digits + " .,'-"


class BivlaEnv(gym.Env):
    """One task of the workcell under bilateral control (see the module docstring).

    Args:
        task: ``two-target``, ``two-source`` or ``three-ball``. condition: ``up`` or ``down``
            (the default of every reset). time_limit: sim s per episode (``None``: the
            task's). render_mode: ``rgb_array`` (the overhead camera) or ``None``.
    """

    metadata: Final = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(
        self,
        task: str = "two-target",
        condition: str = "up",
        time_limit: float | None = None,
        render_mode: str | None = None,
    ) -> None:
        from services.controller.control.config import ControllerConfig
        from services.simulator.tasks import make_task

        self.task_name, self.condition, self.time_limit = task, condition, time_limit
        self.task = make_task(task)
        if condition not in self.task.conditions:
            raise ValueError(f"{task} has no condition {condition!r}; {self.task.conditions}")
        self.render_mode = render_mode
        self.config = ControllerConfig()
        self.frames: FrameSettings = RobotSettings().frame_settings()
        self.action_space = _action_space(self.config)
        self.observation_space = _observation_space((self.frames.height, self.frames.width))
        self._timer = LoopTimer(ClockMode.LOCKSTEP)
        self._scene: Scene | None = None
        self._cameras: Any = None
        self._judge: Any = None
        self._start, self._instruction = 0.0, ""
        self._previous = np.zeros((3, N_JOINTS))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """A new scene: ``seed`` (default: drawn from the env's generator) randomises it as the
        robot's reset does; ``options["condition"]`` overrides the env's condition."""
        super().reset(seed=seed)
        condition = (options or {}).get("condition", self.condition)
        scene_seed = int(seed if seed is not None else self.np_random.integers(0, 2**31 - 1))
        self._open(condition, scene_seed)
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict]:
        if self._scene is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        target = np.asarray(action, dtype=np.float64).reshape(3, N_JOINTS)
        controller, before = self._scene.controller, self._judge.outcome
        for tick in range(1, TICKS_PER_STEP + 1):
            w = tick / TICKS_PER_STEP
            reference = (1.0 - w) * self._previous + w * target
            if controller.mode is Mode.AUTONOMOUS:
                controller.set_leader_reference(reference[0], reference[1], reference[2])
            self._scene.loop.tick()
        self._previous = target
        self._judge.update(self._state())
        outcome = self._judge.outcome
        scored = before is None and outcome is not None and outcome.value == "success"
        reward = 1.0 if scored else 0.0
        terminated = outcome is not None or controller.mode is Mode.FAULT
        return self._observation(), reward, terminated, False, self._info()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self._cameras is None:
            return None
        return self._cameras.render("overhead")

    def close(self) -> None:
        if self._cameras is not None:
            self._cameras.close()
            self._cameras = None

    # -- internals ---------------------------------------------------------------------
    def _open(self, condition: str, seed: int) -> None:
        from services.simulator.cameras import Cameras
        from services.simulator.judge import Judge

        self._scene = scene = load_scene(
            self.task_name, condition, seed, self._timer, self._scene, self.config
        )
        if self._cameras is None or self._cameras.workcell is not scene.workcell:
            self.close()
            self._cameras = Cameras(scene.workcell, size=(self.frames.height, self.frames.width))
        for _ in range(SETTLE_TICKS):
            scene.loop.tick()
        scene.controller.set_mode(Mode.AUTONOMOUS)  # the reference starts at the follower
        self._previous = scene.controller.joint_state(FOLLOWER)
        info = scene.info
        limit = self.time_limit or info.time_limit
        self._judge = Judge(info.target_xy, info.source_xy, limit)
        self._start, self._instruction = scene.workcell.time, info.instruction

    def _state(self) -> Any:
        import dataclasses

        state = self._scene.workcell.sim_state()
        return dataclasses.replace(state, time=state.time - self._start)

    def _observation(self) -> dict[str, Any]:
        follower = self._scene.controller.joint_state(FOLLOWER).reshape(-1)
        return {
            "observation.state": follower.astype(np.float32),
            "observation.images.overhead": self._image("overhead"),
            "observation.images.gripper": self._image("gripper"),
            "task": self._instruction,
        }

    def _image(self, camera: str) -> np.ndarray:
        """The camera's view now, as a policy decodes the robot's frame of it."""
        frame = encode_frame(self._cameras.render(camera), camera, 0.0, 0, None, self.frames)
        if frame.encoding is not FrameEncoding.JPEG:
            return np.frombuffer(frame.data, np.uint8).reshape(frame.height, frame.width, 3)
        bgr = cv2.imdecode(np.frombuffer(frame.data, np.uint8), cv2.IMREAD_COLOR)
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    def _info(self) -> dict[str, Any]:
        judge, controller = self._judge, self._scene.controller
        phases = {e.kind.value: round(e.time, 3) for e in judge.events if not e.is_outcome}
        outcome = judge.outcome.value if judge.outcome is not None else None
        if outcome is None and controller.mode is Mode.FAULT:
            outcome = "fault"
        return {
            "phases": phases, "outcome": outcome, "is_success": outcome == "success",
            "fault": controller.fault_reason or "", "condition": self._scene.info.condition,
            "seed": self._scene.info.seed,
        }  # fmt: skip


def _action_space(config: Any) -> spaces.Box:
    lim = config.limits
    angle_lo, angle_hi = np.asarray(lim.angle_min), np.asarray(lim.angle_max)
    vel, tau = np.asarray(lim.velocity_max), np.asarray(lim.torque_max)
    low = np.concatenate([angle_lo, -vel, -tau]).astype(np.float32)
    high = np.concatenate([angle_hi, vel, tau]).astype(np.float32)
    return spaces.Box(low, high, (STATE_DIM,), np.float32)


def _observation_space(image_size: tuple[int, int]) -> spaces.Dict:
    image = spaces.Box(0, 255, (*image_size, 3), np.uint8)
    return spaces.Dict({
        "observation.state": spaces.Box(-MAX_STATE_ABS, MAX_STATE_ABS, (STATE_DIM,), np.float32),
        "observation.images.overhead": image,
        "observation.images.gripper": image,
        "task": spaces.Text(max_length=200, min_length=1, charset=TEXT_CHARS),
    })  # fmt: skip
