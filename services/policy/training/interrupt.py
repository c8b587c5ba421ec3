"""Ctrl-C during training: finish the optimizer step, then stop (so the step is saved whole)."""

from __future__ import annotations

import logging
import signal
import threading
from types import FrameType
from typing import Any

log = logging.getLogger(__name__)


class StepInterrupt:
    """Ctrl-C during training ends it after the current optimizer step, never inside one (a
    half-applied update would be saved); a second Ctrl-C interrupts at once. Outside the main
    thread, where signal handlers cannot be set, Ctrl-C acts as usual."""

    def __init__(self) -> None:
        self.requested = False
        self.mid_step = False  # the second Ctrl-C: the model may hold a half-applied step
        self._previous: Any = None

    def __enter__(self) -> StepInterrupt:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            self.mid_step = True
            raise KeyboardInterrupt
        self.requested = True
        log.warning("Ctrl-C: stopping after this step (again to stop now)")

    def check(self) -> None:
        """Raise ``KeyboardInterrupt`` if Ctrl-C came during the step just done."""
        if self.requested:
            raise KeyboardInterrupt
