"""Commands that register themselves: the modules of an entry-point group (``pyproject.toml``'s
``[project.entry-points."bivla.commands"]`` and ``"bivla.benches"``), each with
``register(subparsers)``. Another installed package can add commands the same way.

``"bivla.process_setup"`` holds functions (no arguments) that ``bivla`` calls before it loads
any command module: what a library reads once, at import, must be set before then (the
simulator's MuJoCo GL backend). The core so names no service."""

from __future__ import annotations

import argparse
from importlib.metadata import entry_points

from bivla.errors import ConfigError


def register_group(group: str, subparsers: argparse._SubParsersAction) -> int:
    """Call ``register(subparsers)`` of every module of the entry-point ``group``, in the order
    of their names; returns how many.

    Raises:
        ConfigError: the group is empty (the package is not installed, only on the path).
    """
    found = sorted(entry_points(group=group), key=lambda point: point.name)
    if not found:
        raise ConfigError(
            f"no {group} entry points: install the package (make setup, or pip install -e .) "
            "rather than only putting it on PYTHONPATH"
        )
    for point in found:
        point.load().register(subparsers)
    return len(found)


def run_process_setup(group: str = "bivla.process_setup") -> list[str]:
    """Call every function of the entry-point ``group``, in the order of their names; returns
    their names. Call it before :func:`register_group` loads the command modules."""
    found = sorted(entry_points(group=group), key=lambda point: point.name)
    for point in found:
        point.load()()
    return [point.name for point in found]
