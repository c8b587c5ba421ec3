"""The ``bivla`` command line: every command has help, topics lists every key."""

from __future__ import annotations

import json
import os
import re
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


SERVICE_MAINS = [
    ("controller", ["robot"]),
    ("policy", ["policy", "serve"]),
    ("gateway", ["gateway"]),
    ("language", ["language", "serve"]),
    ("recorder", None),
]


def _flags(help_text: str) -> set[str]:
    return set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", help_text)) - {"--help"}


@pytest.mark.parametrize(("package", "command"), SERVICE_MAINS)
def test_each_service_main_takes_its_bivla_command_s_flags(package, command) -> None:
    """``python -m services.<package>`` parses in its ``__main__`` only, with the flags of the
    ``bivla`` command that runs the same service, plus ``--log-level``."""
    result = subprocess.run([sys.executable, "-m", f"services.{package}", "--help"],
                            capture_output=True, text=True, timeout=60)  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"usage: python -m services.{package}")
    flags = _flags(result.stdout)
    same = _flags(bivla(*command, "--help").stdout) if command else {"--root", "--robot"}
    assert flags == same | {"--log-level"}


def test_a_service_main_error_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from bivla.cli.standalone import run_main
    from bivla.errors import ConfigError

    def add(parser) -> None:
        parser.add_argument("--seed", type=int)

    def fail(args) -> int:
        raise ConfigError(f"seed: {args.seed} is not allowed")

    assert run_main("python -m services.x", "x", "", add, fail, argv=["--seed", "3"]) == 2
    assert capsys.readouterr().err == "x: error: seed: 3 is not allowed\n"
    assert run_main("python -m services.x", "x", "", add, lambda args: None, argv=[]) == 0


def test_bivla_picks_mujocos_gl_backend_before_it_loads_the_commands() -> None:
    """``bivla.process_setup`` runs first, so a command that renders works even when it does not
    call ``gl.configure()`` itself (``bench tick`` once did not)."""
    probe = (
        "import os\nfrom bivla.cli.main import main\n"
        "try:\n    main(['--version'])\nexcept SystemExit:\n    pass\n"
        "print(os.environ.get('MUJOCO_GL'))"
    )
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, env=env
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split()[-1] in ("egl", "osmesa")
