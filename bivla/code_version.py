"""Which code a process runs: the git commit of the checkout this package was loaded from.

Training runs record it in ``config.json`` (``code``) and ``bivla reproduce`` in its stage
records, so that a result names the code that made it. Taken once, as the work begins: a commit
made while a run goes on does not change what the running process has loaded.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Final

GIT_TIMEOUT_S: Final = 10.0
UNKNOWN: Final = "unknown"
"""The commit of code that is not in a git checkout (an installed wheel, a copied tree)."""


def code_commit(where: Path | None = None) -> str:
    """``git rev-parse HEAD`` of the checkout holding ``where`` (default: this package), with
    ``+dirty`` when tracked files have uncommitted changes; :data:`UNKNOWN` outside a checkout
    or without git."""
    folder = where or Path(__file__).resolve().parent
    try:
        head = _git(folder, "rev-parse", "HEAD")
        dirty = _git(folder, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return UNKNOWN
    return head + ("+dirty" if dirty else "")


def _git(folder: Path, *args: str) -> str:
    result = subprocess.run(
        ["git", "-C", str(folder), *args],
        capture_output=True, text=True, timeout=GIT_TIMEOUT_S, check=True,
    )  # fmt: skip
    return result.stdout.strip()
