"""Commands that register themselves: the modules of an entry-point group (``pyproject.toml``'s
``[project.entry-points."bivla.commands"]`` and ``"bivla.benches"``), each with
``register(subparsers)``. Another installed package can add commands the same way."""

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
