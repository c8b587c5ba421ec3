"""Closed loop: `bivla run` starts router, policy server and robot and runs an episode."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from loopback import free_port
from policy_helpers import trained_tiny_checkpoint

pytestmark = [pytest.mark.network, pytest.mark.slow]


def test_bivla_run_drives_a_lockstep_episode_to_an_outcome(tmp_path: Path) -> None:
    checkpoint = trained_tiny_checkpoint(tmp_path / "tiny-bi-act", variant="bi-act")
    port = free_port(range(27600, 27700))
    result = subprocess.run(
        [sys.executable, "-m", "bivla.cli.main", "run", "--task", "two-target", "--condition",
         "up", "--seeds", "1", "--policy", str(checkpoint), "--port", str(port), "--json"],
        capture_output=True, text=True, timeout=300, env=dict(os.environ),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout)
    episode = report["episodes"][0]
    assert episode["outcome"] in ("success", "dropped", "timeout", "fault"), episode
    assert set(report["rates"]) == {"pick", "move", "place", "overall"}
    assert "policy" in result.stderr  # the launcher prefixed the policy server's log
    assert f"seed {episode['seed']}: {episode['outcome']}" in result.stderr  # progress
    assert len(episode["final_ball_xy"]) == 2 and isinstance(episode["ball_in"], list)
    where = ",".join(episode["ball_in"]) or "no target"
    assert f"ball in {where}" in result.stderr
    assert sum(report["ball_in"].values()) == 1
