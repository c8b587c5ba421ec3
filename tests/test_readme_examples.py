"""The README's examples without a bivla import run against a live robot over loopback Zenoh.

The code is taken from the README (the python block after each ``<!-- example:NAME -->``
marker) and run as its own process with ``BIVLA_ZENOH_CONNECT`` pointing at the test's router:
the control example resets a scene and starts an episode, the subscriber prints 100 joint
samples while it runs.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from processes import ServiceProcess, client_env, wait_for_token

from bivla.bus import BusSettings, open_session

pytestmark = [pytest.mark.network, pytest.mark.slow]
README = Path(__file__).resolve().parents[1] / "README.md"


def example(name: str) -> str:
    """The python code block after ``<!-- example:name -->`` in the README."""
    text = README.read_text()
    match = re.search(rf"<!-- example:{name} -->\n```python\n(.*?)\n```", text, re.S)
    assert match, f"README lost its {name} example"
    return match.group(1)


def run_example(name: str, endpoint: str, folder: Path) -> subprocess.CompletedProcess:
    script = folder / f"{name}.py"
    script.write_text(example(name))
    # -I: isolated, so the example sees neither this checkout nor PYTHONPATH: no bivla import
    return subprocess.run(
        [sys.executable, "-I", str(script)],
        env=client_env(endpoint),
        capture_output=True,
        text=True,
        timeout=60,
        cwd=folder,
    )


@pytest.fixture(scope="module")
def robot(router_endpoint: str, tmp_path_factory) -> Iterator[ServiceProcess]:
    log = tmp_path_factory.mktemp("robot") / "robot.log"
    process = ServiceProcess("services.controller", [], client_env(router_endpoint), log)
    bus = BusSettings(mode="client", connect=[router_endpoint], connect_timeout_ms=3000)
    try:
        with open_session(bus) as session:
            wait_for_token(session, "robot", 60, process)
        yield process
        assert process.exit_after(signal.SIGTERM) < 2.0, process.text()
    finally:
        process.kill()


def test_the_examples_import_no_bivla() -> None:
    for name in ("subscriber", "control"):
        assert "bivla" not in "".join(re.findall(r"^(?:import|from) .*$", example(name), re.M))


def test_the_control_example_resets_and_starts_an_episode(robot, router_endpoint, tmp_path):
    result = run_example("control", router_endpoint, tmp_path)
    assert result.returncode == 0, result.stderr + robot.text()[-2000:]
    reset, start = result.stdout.splitlines()
    assert reset == "reset True two-target up"
    assert start.startswith("start True teleop ") and "two-target-up-s0" in start


def test_the_subscriber_example_decodes_100_joint_samples(robot, router_endpoint, tmp_path):
    result = run_example("subscriber", router_endpoint, tmp_path)
    assert result.returncode == 0, result.stderr + robot.text()[-2000:]
    lines = result.stdout.splitlines()
    assert len(lines) == 100 and all(line.startswith("joint_sample ") for line in lines)
    seqs = [int(line.split()[1]) for line in lines]
    assert seqs == sorted(seqs) and seqs[-1] - seqs[0] >= 99
