"""code_commit against real git checkouts made for the test."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from bivla.code_version import UNKNOWN, code_commit

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def _git(folder: Path, *args: str) -> str:
    env = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t",
           "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"}  # fmt: skip
    done = subprocess.run(["git", "-C", str(folder), *args], capture_output=True, text=True,
                          check=True, env=env)  # fmt: skip
    return done.stdout.strip()


def test_this_checkout_has_a_commit() -> None:
    assert re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", code_commit())


def test_a_clean_checkout_gives_its_head_and_an_edit_marks_it_dirty(tmp_path: Path) -> None:
    _git(tmp_path, "init", "-q")
    (tmp_path / "code.py").write_text("x = 1\n")
    _git(tmp_path, "add", "code.py")
    _git(tmp_path, "commit", "-q", "-m", "first")
    head = _git(tmp_path, "rev-parse", "HEAD")
    assert code_commit(tmp_path) == head
    (tmp_path / "notes.txt").write_text("untracked files do not change the code\n")
    assert code_commit(tmp_path) == head
    (tmp_path / "code.py").write_text("x = 2\n")
    assert code_commit(tmp_path) == head + "+dirty"


def test_outside_a_checkout_it_is_unknown(tmp_path: Path) -> None:
    assert code_commit(tmp_path) == UNKNOWN
