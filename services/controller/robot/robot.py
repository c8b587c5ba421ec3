"""The robot: :class:`~services.controller.robot.core.RobotCore` (state, loop, outputs) and
what its control commands do: reset, start, stop, e-stop, clear-fault and set-instruction. They
run on the loop thread between ticks; a refused command raises
:class:`~bivla.errors.RequestError` (with a code) and changes nothing. Nothing here imports
zenoh: :mod:`services.controller.robot.transport` supplies the outputs and links."""

from __future__ import annotations

import dataclasses
import time

from bivla.errors import BivlaError, PlantFault, RequestError
from bivla.messages import ControlAction, ControlRequest, EventKind, Outcome, RobotStatus
from services.controller.control.modes import Mode
from services.controller.robot.core import RobotCore
from services.controller.robot.episode import AutonomousEpisode, EpisodeInfo, TeleopEpisode
from services.controller.robot.ports import Instruction
from services.controller.sim.scene import load_scene


class Robot(RobotCore):
    """The robot service's logic: the loop of :class:`RobotCore` and the command handlers."""

    def execute(self, action: ControlAction, request: ControlRequest) -> RobotStatus:
        """Carry out one control command; raises :class:`RequestError` to refuse it."""
        handlers = {
            ControlAction.RESET: self._reset,
            ControlAction.START: self._start,
            ControlAction.STOP: self._stop,
            ControlAction.ESTOP: self._estop,
            ControlAction.CLEAR_FAULT: self._clear_fault,
            ControlAction.SET_INSTRUCTION: self._set_instruction,
            ControlAction.STATUS: lambda r: None,
        }
        handlers[action](request)
        return self._publish_status()

    def _reset(self, request: ControlRequest) -> None:
        if self.episode is not None:
            raise RequestError(
                f"episode {self.episode.info.id} is running; stop it first", code="busy"
            )
        self._refuse_in_fault("reset")
        task = request.task or self.scene.info.task
        condition = request.condition or self.scene.info.condition
        seed = 0 if request.seed is None else request.seed
        if seed < 0:
            raise RequestError(f"seed must be >= 0, got {seed}")
        if request.time_limit is not None and not request.time_limit > 0:
            raise RequestError(f"time_limit must be > 0 s, got {request.time_limit}")
        try:
            scene = load_scene(
                task, condition, seed, self.timer, previous=self.scene,
                plant_factory=self.plant_factory,
            )  # fmt: skip
        except BivlaError as exc:
            raise RequestError(str(exc)) from None
        if scene.workcell is not self.scene.workcell:
            self.frames.close()
            self.scene = scene
            self.frames = self._frame_source()
        else:
            self.scene = scene
            self.frames.forget()  # the last frames show the previous scene
        if request.time_limit is not None:
            self.scene.info = dataclasses.replace(self.scene.info, time_limit=request.time_limit)
        self.instruction = None
        self._last_mode = None
        detail = {"task": task, "condition": condition, "seed": seed}
        self._event(EventKind.RESET, detail={**detail, "time_limit": self.scene.info.time_limit})
        self.settle()

    def _start(self, request: ControlRequest) -> None:
        mode = request.mode or Mode.TELEOP
        if self.episode is not None:
            raise RequestError(f"episode {self.episode.info.id} is already running", code="busy")
        self._refuse_in_fault("start an episode")
        if mode not in (Mode.TELEOP, Mode.AUTONOMOUS):
            raise RequestError(f"an episode runs in teleop or autonomous, not {mode.value}")
        if self.scene.used:
            raise RequestError("this scene already ran an episode; reset it first", code="conflict")
        if mode is Mode.AUTONOMOUS and self.policy is None:
            raise RequestError(
                "no policy link: autonomous episodes need a policy service", code="unavailable"
            )
        self.scene.used = True
        self.episodes_run += 1
        info = self._episode_info(mode)
        if mode is Mode.TELEOP:
            self.episode = TeleopEpisode(self.scene, info)
        else:
            self._chunks.clear()
            self.episode = AutonomousEpisode(
                self.scene,
                info,
                self.executor,
                self.build_observation,
                self.settings.stale_timeout_s,
                hold_timeout_s=self.settings.hold_timeout_s,
            )
        self._event(EventKind.EPISODE_STARTED, detail=info.detail())

    def _episode_info(self, mode: Mode) -> EpisodeInfo:
        ep = self.scene.info
        text = self.instruction.text if self.instruction else ep.instruction
        stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
        episode_id = f"{stamp}-{ep.task}-{ep.condition}-s{ep.seed}-{self.episodes_run:04d}"
        return EpisodeInfo(
            episode_id, mode, ep.task, ep.condition, ep.seed, text, self.scene.workcell.time
        )

    def _stop(self, request: ControlRequest) -> None:
        if self.episode is None:
            raise RequestError("no episode is running", code="conflict")
        self._end_episode(Outcome.STOPPED, "stopped by request")

    def _estop(self, request: ControlRequest) -> None:
        self.scene.controller.fault("e-stop")
        self.scene.plant.halt()
        self._event(EventKind.FAULT, reason="e-stop")
        if self.episode is not None:
            self._end_episode(Outcome.FAULT, "e-stop")

    def _clear_fault(self, request: ControlRequest) -> None:
        if self.scene.controller.mode is not Mode.FAULT:
            raise RequestError("the robot is not in fault", code="conflict")
        try:
            self.scene.plant.resume()
            if self.plant_factory is not None:  # real arms went limp: restart at rest
                self.scene.controller.reset(self.scene.plant.read_angles())
        except PlantFault as exc:
            raise RequestError(f"cannot clear the fault: {exc}", code="fault") from None
        self.scene.controller.reset_fault()
        self._event(EventKind.FAULT_CLEARED)

    def _set_instruction(self, request: ControlRequest) -> None:
        if not request.text:
            raise RequestError("set_instruction needs a non-empty text")
        if request.embedding is not None and not request.encoder:
            raise RequestError("an embedding needs the name of its encoder")
        self.instruction = Instruction(request.text, request.embedding, request.encoder)
        self._event(
            EventKind.INSTRUCTION,
            reason=request.text,
            detail={"encoder": request.encoder or "", "id": request.instruction_id or ""},
        )

    def _refuse_in_fault(self, what: str) -> None:
        controller = self.scene.controller
        if controller.mode is Mode.FAULT:
            raise RequestError(
                f"cannot {what}: the robot is in fault ({controller.fault_reason});"
                " clear the fault first",
                code="fault",
            )
