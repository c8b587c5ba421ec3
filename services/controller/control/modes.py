"""Controller modes and their explicit transitions, with a latched fault and its reason.

Allowed changes (anything else raises :class:`ModeTransitionError`):

* ``hold`` -> ``teleop`` | ``autonomous``
* ``teleop`` | ``autonomous`` -> ``hold``
* any -> ``fault`` (a limit breach or an e-stop), latched with the first reason
* ``fault`` -> ``hold`` only through :meth:`ModeMachine.reset_fault`
"""

from __future__ import annotations

from bivla.messages import RobotMode
from services.controller.errors import ModeTransitionError

Mode = RobotMode
"""What drives the leader side of the law (the wire enum :class:`bivla.messages.RobotMode`)."""


_ALLOWED: dict[Mode, frozenset[Mode]] = {
    Mode.HOLD: frozenset({Mode.HOLD, Mode.TELEOP, Mode.AUTONOMOUS}),
    Mode.TELEOP: frozenset({Mode.TELEOP, Mode.HOLD}),
    Mode.AUTONOMOUS: frozenset({Mode.AUTONOMOUS, Mode.HOLD}),
    Mode.FAULT: frozenset(),
}


class ModeMachine:
    """The current mode; starts in ``hold``."""

    def __init__(self) -> None:
        self.mode = Mode.HOLD
        self.fault_reason: str | None = None
        self.changes = 0

    def request(self, mode: Mode | str) -> bool:
        """Change to ``mode`` (``fault`` is entered only through :meth:`fault`).

        Returns True when the mode changed, False when it already was ``mode``.
        Raises :class:`ModeTransitionError` for a change the table does not allow.
        """
        target = Mode(mode)
        if target is Mode.FAULT:
            raise ModeTransitionError("enter fault with fault(reason), not request('fault')")
        if target not in _ALLOWED[self.mode]:
            why = f" ({self.fault_reason}); reset_fault() first" if self.mode is Mode.FAULT else ""
            raise ModeTransitionError(f"cannot go from {self.mode.value} to {target.value}{why}")
        changed = target is not self.mode
        self.mode = target
        self.changes += changed
        return changed

    def fault(self, reason: str) -> None:
        """Latch ``fault``; the first reason is kept until :meth:`reset_fault`."""
        if self.mode is not Mode.FAULT:
            self.mode = Mode.FAULT
            self.fault_reason = reason
            self.changes += 1

    def reset_fault(self) -> None:
        """Leave ``fault`` for ``hold`` and clear the reason (no-op when not faulted)."""
        if self.mode is Mode.FAULT:
            self.mode = Mode.HOLD
            self.fault_reason = None
            self.changes += 1
