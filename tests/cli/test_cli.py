"""The ``bivla`` command line: every command has help, topics lists every key."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from bivla.cli.main import build_parser
from bivla.keys import TOPICS


def bivla(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "bivla.cli.main", *args], capture_output=True, text=True, timeout=60
    )


def test_topics_json_lists_every_key() -> None:
    result = bivla("topics", "--json")
    assert result.returncode == 0, result.stderr
    listed = json.loads(result.stdout)
    assert [row["key"] for row in listed] == [spec.template for spec in TOPICS]
    joints = listed[0]
    assert joints["kind"] == "pub" and joints["message"] == "JointSample"
    assert "recorder" in joints["subscribers"]


def command_names() -> list[str]:
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return sorted(sub.choices)


@pytest.mark.parametrize("command", command_names())
def test_every_command_has_help(command: str) -> None:
    result = bivla(command, "--help")
    assert result.returncode == 0, result.stderr
    assert "usage: bivla" in result.stdout


def test_a_config_error_is_one_line_not_a_traceback() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "bivla.cli.main", "echo", "bivla/**", "--connect", "nonsense"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "not a Zenoh endpoint" in result.stderr
    assert "Traceback" not in result.stderr


def test_commands_register_themselves_through_entry_points() -> None:
    """The core names no command module: each is an entry point of bivla.commands (or
    bivla.benches) and adds at least one command; the set of commands is the one users know."""
    import argparse
    from importlib.metadata import entry_points

    from bivla.cli.plugins import register_group
    from bivla.errors import ConfigError

    for group in ("bivla.commands", "bivla.benches"):
        for point in entry_points(group=group):
            sub = argparse.ArgumentParser().add_subparsers()
            point.load().register(sub)
            assert sub.choices, f"{group} entry point {point.name} adds no command"
    assert {"robot", "train", "eval", "bench", "arms", "view", "export", "up"} <= set(
        command_names()
    )
    with pytest.raises(ConfigError, match=r"no bivla\.nothing entry points: install the package"):
        register_group("bivla.nothing", argparse.ArgumentParser().add_subparsers())
